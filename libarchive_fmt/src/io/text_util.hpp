// text_util.hpp: small helpers shared by the text readers and writers (TRC, CSV): line splitting,
// locale-independent number parsing (std::from_chars) and shortest round-trip number formatting.
#pragma once

#include <charconv>
#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "mocarc/files.hpp"
#include "mocarc/recording.hpp"

namespace mocarc::textio {

// One line of the input without its end-of-line bytes (\n, \r\n), with its 1-based number.
struct Line {
  std::string_view text;
  std::size_t number = 0;
};

// Splits on \n; a trailing \r (CRLF files) is removed. A final line without \n is kept.
inline std::vector<Line> split_lines(std::string_view text) {
  std::vector<Line> lines;
  std::size_t start = 0, n = 1;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view l = text.substr(start, end - start);
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    lines.push_back({l, n++});
    start = end + 1;
  }
  return lines;
}

inline bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f'; }

inline std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

// A line holding only white space (and, for CSV, delimiters) is blank.
inline bool is_blank(std::string_view s, char delimiter = '\t') {
  for (char c : s)
    if (!is_space(c) && c != delimiter) return false;
  return true;
}

// Splits on `delim`, keeping empty fields, each field trimmed of spaces/CR. Reuses `out`.
inline void split_fields(std::string_view line, char delim, std::vector<std::string_view>& out) {
  out.clear();
  std::size_t start = 0;
  while (true) {
    const std::size_t end = line.find(delim, start);
    if (end == std::string_view::npos) {
      out.push_back(trim(line.substr(start)));
      return;
    }
    out.push_back(trim(line.substr(start, end - start)));
    start = end + 1;
  }
}

// Splits on runs of spaces and tabs (no empty tokens).
inline std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_space(line[i])) ++i;
    const std::size_t b = i;
    while (i < line.size() && !is_space(line[i])) ++i;
    if (i > b) out.push_back(line.substr(b, i - b));
  }
  return out;
}

enum class NumberKind { value, blank, nan, invalid };

// Parses a whole field as a double with std::from_chars (locale independent). Blank fields and nan/NaN/NAN
// (any case, as written by OpenSim's streams) are reported apart; infinities and trailing text are invalid.
inline NumberKind parse_number(std::string_view s, double& out) {
  s = trim(s);
  if (s.empty()) return NumberKind::blank;
  if (s.front() == '+') s.remove_prefix(1);  // from_chars rejects a leading '+'
  const char* b = s.data();
  const char* e = s.data() + s.size();
  const auto r = std::from_chars(b, e, out, std::chars_format::general);
  if (r.ec == std::errc::result_out_of_range) return NumberKind::invalid;
  if (r.ec != std::errc() || r.ptr != e) return NumberKind::invalid;
  if (std::isnan(out)) return NumberKind::nan;
  if (!std::isfinite(out)) return NumberKind::invalid;
  return NumberKind::value;
}

// A whole-field integer; "12" and also "12.0" (some writers print frame numbers as doubles).
inline bool parse_integer(std::string_view s, std::int64_t& out) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const char* e = s.data() + s.size();
  const auto r = std::from_chars(s.data(), e, out);
  if (r.ec == std::errc() && r.ptr == e && !s.empty()) return true;
  double d = 0;
  if (parse_number(s, d) != NumberKind::value || d != std::floor(d) || std::fabs(d) > 9.0e15) return false;
  out = static_cast<std::int64_t>(d);
  return true;
}

// Shortest text that parses back to the same double (std::to_chars without precision).
inline void append_number(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

inline std::string number_text(double v) {
  std::string s;
  append_number(s, v);
  return s;
}

inline void append_integer(std::string& out, std::int64_t v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

// "mm", "cm" or "m" in any case ("MM", "Mm"); nullopt for anything else.
inline std::optional<std::string> normalize_units(std::string_view u) {
  u = trim(u);
  std::string s;
  for (char c : u) s.push_back(static_cast<char>((c >= 'A' && c <= 'Z') ? c - 'A' + 'a' : c));
  if (s == "mm" || s == "cm" || s == "m") return s;
  return std::nullopt;
}

inline bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    char x = a[i], y = b[i];
    if (x >= 'A' && x <= 'Z') x = static_cast<char>(x - 'A' + 'a');
    if (y >= 'A' && y <= 'Z') y = static_cast<char>(y - 'A' + 'a');
    if (x != y) return false;
  }
  return true;
}

// Offset of the first NUL byte, or npos. Text formats never contain one; binary files almost always do.
inline std::size_t find_nul(std::string_view text) { return text.find('\0'); }

// The text with a leading UTF-8 byte-order mark removed.
inline std::string_view strip_bom(std::string_view text) {
  if (text.size() >= 3 && static_cast<unsigned char>(text[0]) == 0xEF &&
      static_cast<unsigned char>(text[1]) == 0xBB && static_cast<unsigned char>(text[2]) == 0xBF)
    text.remove_prefix(3);
  return text;
}

// Digits after the decimal point in a number's text ("0.017" -> 3; exponents are ignored).
inline int decimals_of(std::string_view s) {
  const std::size_t dot = s.find('.');
  if (dot == std::string_view::npos) return 0;
  std::size_t e = dot + 1;
  while (e < s.size() && s[e] >= '0' && s[e] <= '9') ++e;
  return static_cast<int>(e - dot - 1);
}

// The frame rate of a Time column printed with `decimals` digits (n >= 2 rows, increasing). Whole rates that
// every printed time is consistent with are preferred (0, 0.017, 0.033 is 60 Hz, not 60.6 Hz); otherwise the
// mean step. Returns 0 if the column cannot give a rate.
inline double rate_from_times(const std::vector<double>& t, int decimals) {
  const std::size_t n = t.size();
  if (n < 2) return 0.0;
  const double span = t.back() - t.front();
  if (!(span > 0) || !std::isfinite(span)) return 0.0;
  const double steps = static_cast<double>(n - 1);
  const double estimate = steps / span;
  const double q = 0.5 * std::pow(10.0, -std::min(decimals, 15)) + 1e-12 * std::fabs(t.back());
  const double lo = steps / (span + 2 * q);
  const double hi = span > 2 * q ? steps / (span - 2 * q) : estimate * 2;
  // First assume the first time is exact (usually 0) so every time is within q of t0 + r/rate; then allow
  // the first time to be rounded too (2q).
  for (const double tolerance : {q * 1.0001, 2 * q}) {
    double best = 0.0, best_distance = INFINITY;
    const double first = std::ceil(lo), last = std::min(std::floor(hi), first + 1000);
    for (double c = first; c <= last; c += 1) {
      if (c <= 0) continue;
      bool consistent = true;
      for (std::size_t r = 0; r < n && consistent; ++r)
        consistent = std::fabs(t[r] - t.front() - static_cast<double>(r) / c) <= tolerance + 1e-12;
      if (consistent && std::fabs(c - estimate) < best_distance) best = c, best_distance = std::fabs(c - estimate);
    }
    if (best > 0) return best;
  }
  const double best = estimate;
  return best;
}

// "unnamed_<k>" with k the 1-based marker position: the name given to a marker whose label is empty.
inline std::string generated_name(std::size_t index0) { return "unnamed_" + std::to_string(index0 + 1); }

// Short quotation of a field for messages (long fields are cut).
inline std::string quote_field(std::string_view s) {
  std::string q = "'";
  q.append(s.substr(0, 40));
  if (s.size() > 40) q += "...";
  q += "'";
  return q;
}

// The text writers' data rows, one per frame: the frame number, the time (first_time + f / rate), then x, y, z
// of every marker (three empty fields for a gap), fields separated by `sep`. They follow `head` (the header
// lines) and go to `write` in pieces of about kPieceBytes (files.hpp), so that a long take's text is never held
// whole.
inline void write_frame_rows(std::string head, const Recording& rec, char sep, double first_time,
                             const std::function<void(std::string_view)>& write) {
  std::string out = std::move(head);
  out.reserve(kPieceBytes + 4096);
  for (std::size_t fr = 0; fr < rec.n_frames; ++fr) {
    append_integer(out, rec.first_frame + static_cast<std::int64_t>(fr));
    out += sep;
    append_number(out, first_time + static_cast<double>(fr) / rec.rate_hz);
    for (std::size_t m = 0; m < rec.n_markers(); ++m) {
      if (!rec.is_valid(fr, m)) {
        out.append(3, sep);
        continue;
      }
      for (int a = 0; a < 3; ++a) {
        out += sep;
        append_number(out, rec.at(fr, m, a));
      }
    }
    out += '\n';
    if (out.size() >= kPieceBytes) {
      write(out);
      out.clear();
    }
  }
  write(out);
}
// The pieces a writer hands on, joined (the writers' whole-text forms).
inline std::string joined(const std::function<void(const std::function<void(std::string_view)>&)>& produce) {
  std::string all;
  produce([&](std::string_view piece) { all.append(piece); });
  return all;
}

}  // namespace mocarc::textio
