// csv.cpp: the two CSV dialects mocarc reads, detected from the content:
//   * the Vicon Nexus trajectory export ("Trajectories", rate, subject:marker names every 3 columns,
//     "Frame,Sub Frame,X,Y,Z,...", units, rows; other sections may follow after a blank line);
//   * mocarc's plain CSV (spec/CSV.md): "# key: value" comments, "frame,time,<name>_X,<name>_Y,<name>_Z,...".
// format_csv writes the plain dialect. Fields follow RFC 4180 quoting.
#include "mocarc/csv.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "io/text_util.hpp"

namespace mocarc {

namespace {

using textio::Line;
using textio::NumberKind;

std::string at_line(std::size_t line) { return "line " + std::to_string(line) + ": "; }

// Splits one CSV line into fields (RFC 4180 quotes; a doubled quote inside quotes is one quote). Unquoted fields
// are trimmed. Returns false for an unterminated quote. Views point into `line` or into `storage`.
bool split_csv(std::string_view line, std::vector<std::string>& storage, std::vector<std::string_view>& out) {
  if (line.find('"') == std::string_view::npos) {
    textio::split_fields(line, ',', out);
    return true;
  }
  storage.clear();
  out.clear();
  std::size_t i = 0;
  while (true) {
    std::string field;
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i < line.size() && line[i] == '"') {
      ++i;
      bool closed = false;
      while (i < line.size()) {
        if (line[i] == '"') {
          if (i + 1 < line.size() && line[i + 1] == '"') {
            field.push_back('"');
            i += 2;
            continue;
          }
          ++i;
          closed = true;
          break;
        }
        field.push_back(line[i++]);
      }
      if (!closed) return false;
      while (i < line.size() && line[i] != ',') ++i;  // text after the closing quote is ignored
    } else {
      const std::size_t b = i;
      while (i < line.size() && line[i] != ',') ++i;
      field = std::string(textio::trim(line.substr(b, i - b)));
    }
    storage.push_back(std::move(field));
    if (i >= line.size()) break;
    ++i;  // the comma
    if (i == line.size()) {
      storage.emplace_back();
      break;
    }
  }
  for (const auto& s : storage) out.emplace_back(s);
  return true;
}

long last_non_blank(const std::vector<std::string_view>& f) {
  for (std::size_t j = f.size(); j-- > 0;)
    if (!f[j].empty()) return static_cast<long>(j);
  return -1;
}

bool csv_blank(std::string_view line) { return textio::is_blank(line, ','); }

// Reads the X/Y/Z triples of one row, starting at column `first`, into frame r. Empty/NaN in any axis = gap;
// exact 0,0,0 = gap when options.zero_is_gap. Returns an error message (without the file name) or "".
std::string read_samples(const std::vector<std::string_view>& f, std::size_t first, std::size_t r, Recording& rec,
                         const ReadOptions& options, std::size_t line_number, std::size_t& partial) {
  const std::size_t nm = rec.n_markers();
  for (std::size_t m = 0; m < nm; ++m) {
    const std::size_t base = first + 3 * m;
    double v[3];
    int present = 0;
    for (int a = 0; a < 3; ++a) {
      const NumberKind k = base + a < f.size() ? textio::parse_number(f[base + a], v[a]) : NumberKind::blank;
      if (k == NumberKind::invalid)
        return at_line(line_number) + "field " + std::to_string(base + a + 1) + " " +
               textio::quote_field(f[base + a]) + " is not a number";
      present += k == NumberKind::value ? 1 : 0;
    }
    if (present != 3) {
      partial += present > 0 ? 1 : 0;
      continue;
    }
    if (options.zero_is_gap && v[0] == 0 && v[1] == 0 && v[2] == 0) continue;
    for (int a = 0; a < 3; ++a) rec.at(r, m, a) = v[a];
    rec.valid[r * nm + m] = 1;
  }
  return {};
}

// The data rows of a section: from `d` (after skipping blank lines) to the first blank line.
std::size_t data_end(const std::vector<Line>& lines, std::size_t& d) {
  while (d < lines.size() && csv_blank(lines[d].text)) ++d;
  std::size_t end = d;
  while (end < lines.size() && !csv_blank(lines[end].text)) ++end;
  return end;
}

std::size_t non_blank_after(const std::vector<Line>& lines, std::size_t end) {
  std::size_t n = 0;
  for (std::size_t j = end; j < lines.size(); ++j) n += csv_blank(lines[j].text) ? 0 : 1;
  return n;
}

void name_markers(Recording& rec, const std::vector<std::string>& labels, std::size_t label_line) {
  std::size_t unnamed = 0;
  for (std::size_t m = 0; m < rec.n_markers(); ++m) {
    if (m < labels.size() && !labels[m].empty()) {
      rec.marker_names[m] = labels[m];
    } else {
      rec.marker_names[m] = textio::generated_name(m);
      ++unnamed;
    }
  }
  if (unnamed > 0)
    rec.warnings.push_back(std::to_string(unnamed) + " markers have no name on line " + std::to_string(label_line) +
                           " and were named unnamed_<k> (k = marker position from 1).");
}

// ---- Vicon Nexus trajectory export ----

Result<Recording> parse_nexus(const std::vector<Line>& lines, std::size_t start, const std::string& name,
                              const ReadOptions& options) {
  using namespace textio;
  auto fail = [&](const std::string& msg) { return input_error(name + ": " + msg); };
  std::vector<std::string> storage;
  std::vector<std::string_view> f;
  Recording rec;
  rec.source.format = "csv-nexus";

  // Sections ("Devices", "Trajectories", ...) start with their name; only Trajectories holds markers.
  std::size_t t = start;
  for (; t < lines.size(); ++t) {
    const std::string_view first = trim(lines[t].text.substr(0, lines[t].text.find(',')));
    if (iequals(first, "Trajectories")) break;
  }
  if (t == lines.size()) return fail("no 'Trajectories' section in this Vicon Nexus export");
  if (t + 4 >= lines.size())
    return fail(at_line(lines.back().number) + "the file ends inside the Trajectories header");

  // Rate line.
  const Line& rate_line = lines[t + 1];
  if (!split_csv(rate_line.text, storage, f)) return fail(at_line(rate_line.number) + "unterminated quote");
  {
    double r = 0;
    if (f.empty() || parse_number(f[0], r) != NumberKind::value || !(r > 0))
      return fail(at_line(rate_line.number) + "the frame rate " + quote_field(f.empty() ? "" : f[0]) +
                  " is not a positive number");
    rec.rate_hz = r;
  }
  // Names line: "Subject:Marker" every 3 columns from column 3; kept verbatim.
  const Line& names_line = lines[t + 2];
  if (!split_csv(names_line.text, storage, f)) return fail(at_line(names_line.number) + "unterminated quote");
  std::vector<std::string> labels;
  {
    const long last = last_non_blank(f);
    const std::size_t slots = last >= 2 ? static_cast<std::size_t>(last - 2) / 3 + 1 : 0;
    for (std::size_t k = 0; k < slots; ++k) labels.emplace_back(f[2 + 3 * k]);
    for (std::size_t j = 2; j < f.size(); ++j)
      if (!f[j].empty() && (j - 2) % 3 != 0)
        return fail(at_line(names_line.number) + "marker name " + quote_field(f[j]) + " in column " +
                    std::to_string(j + 1) + " is not at the start of an X,Y,Z group");
  }
  // Column line: Frame,Sub Frame,X,Y,Z,...
  const Line& col_line = lines[t + 3];
  if (!split_csv(col_line.text, storage, f)) return fail(at_line(col_line.number) + "unterminated quote");
  if (f.empty() || !iequals(f[0], "Frame"))
    return fail(at_line(col_line.number) + "expected the column line 'Frame,Sub Frame,X,Y,Z,...'");
  std::size_t xyz_slots = 0;
  {
    const long last = last_non_blank(f);
    xyz_slots = last >= 2 ? static_cast<std::size_t>(last - 2) / 3 + 1 : 0;
  }
  const std::size_t markers = std::max(labels.size(), xyz_slots);
  if (markers == 0) return fail(at_line(col_line.number) + "no markers in the Trajectories section");
  if (xyz_slots != labels.size())
    rec.warnings.push_back("Line " + std::to_string(names_line.number) + " names " + std::to_string(labels.size()) +
                           " markers but line " + std::to_string(col_line.number) + " has " +
                           std::to_string(xyz_slots) + " X,Y,Z groups.");

  // Units line: ",,mm,mm,mm,..." (one unit per coordinate column; all must agree).
  std::size_t d = t + 4;
  rec.units = "mm";
  {
    const Line& unit_line = lines[d];
    if (!split_csv(unit_line.text, storage, f)) return fail(at_line(unit_line.number) + "unterminated quote");
    double dummy = 0;
    const bool is_units_line = f.size() > 2 && f[0].empty() && parse_number(f[2], dummy) == NumberKind::invalid;
    if (is_units_line) {
      std::optional<std::string> units;
      for (std::size_t j = 2; j < f.size(); ++j) {
        if (f[j].empty()) continue;
        auto u = normalize_units(f[j]);
        if (!u)
          return fail(at_line(unit_line.number) + "unknown units " + quote_field(f[j]) + " (expected mm, cm or m)");
        if (units && *units != *u)
          return fail(at_line(unit_line.number) + "mixed units (" + *units + " and " + *u + ") are not supported");
        units = *u;
      }
      if (units) rec.units = *units;
      ++d;
    } else {
      rec.warnings.push_back("The Trajectories section has no units line; millimetres were assumed.");
    }
  }

  std::size_t end = data_end(lines, d);
  const std::size_t n_rows = end - d;
  if (n_rows == 0) return fail(at_line(lines[std::min(d, lines.size() - 1)].number) + "no data rows");
  if (const std::size_t after = non_blank_after(lines, end); after > 0)
    rec.warnings.push_back("The trajectory data end at the blank line " + std::to_string(lines[end].number) + "; " +
                           std::to_string(after) + " non-blank lines after it (other sections) were not read.");

  const std::size_t expected_fields = 2 + 3 * markers;
  rec.marker_names.assign(markers, std::string());
  rec.resize(n_rows, markers);
  std::size_t partial = 0;
  std::int64_t prev = 0;
  bool warned_frames = false, warned_sub = false;
  for (std::size_t r = 0; r < n_rows; ++r) {
    const Line& line = lines[d + r];
    if (!split_csv(line.text, storage, f)) return fail(at_line(line.number) + "unterminated quote");
    const long last = last_non_blank(f);
    if (f.size() < expected_fields || last >= static_cast<long>(expected_fields))
      return fail(at_line(line.number) + "expected " + std::to_string(expected_fields) + " fields, found " +
                  std::to_string(f.size()));
    std::int64_t frame = 0, sub = 0;
    if (!parse_integer(f[0], frame))
      return fail(at_line(line.number) + "frame number " + quote_field(f[0]) + " is not an integer");
    if (!parse_integer(f[1], sub))
      return fail(at_line(line.number) + "sub frame " + quote_field(f[1]) + " is not an integer");
    if (sub != 0 && !warned_sub) {
      rec.warnings.push_back("Line " + std::to_string(line.number) + " has a non-zero Sub Frame; sub frames are not kept.");
      warned_sub = true;
    }
    if (r == 0) {
      rec.first_frame = frame;
    } else if (frame != prev + 1 && !warned_frames) {
      rec.warnings.push_back("Frame numbers are not consecutive (line " + std::to_string(line.number) + " has " +
                             std::to_string(frame) + " after " + std::to_string(prev) +
                             "); frames are counted from the first row.");
      warned_frames = true;
    }
    prev = frame;
    if (std::string e = read_samples(f, 2, r, rec, options, line.number, partial); !e.empty()) return fail(e);
  }
  if (partial > 0)
    rec.warnings.push_back(std::to_string(partial) + " samples had only some of X, Y, Z and were read as gaps.");
  name_markers(rec, labels, names_line.number);

  // Subjects: the part before ':' of "Subject:Marker" names, in order of appearance.
  std::string subjects;
  std::vector<std::string> seen;
  for (const auto& n : rec.marker_names) {
    const std::size_t colon = n.find(':');
    if (colon == std::string::npos) continue;
    std::string s = n.substr(0, colon);
    if (std::find(seen.begin(), seen.end(), s) != seen.end()) continue;
    seen.push_back(s);
    if (!subjects.empty()) subjects += ',';
    subjects += s;
  }
  if (!subjects.empty()) rec.properties.emplace_back("nexus.subjects", subjects);
  return rec;
}

// ---- mocarc plain CSV (spec/CSV.md) ----

Result<Recording> parse_plain(const std::vector<Line>& lines, std::size_t start, const std::string& name,
                              const ReadOptions& options) {
  using namespace textio;
  auto fail = [&](const std::string& msg) { return input_error(name + ": " + msg); };
  std::vector<std::string> storage;
  std::vector<std::string_view> f;
  Recording rec;
  rec.source.format = "csv-plain";

  std::optional<double> rate;
  std::optional<std::int64_t> first_frame;
  std::optional<std::string> units;
  std::size_t i = start;
  for (; i < lines.size(); ++i) {
    const std::string_view l = trim(lines[i].text);
    if (l.empty()) continue;
    if (l.front() != '#') break;
    const std::string_view body = trim(l.substr(1));
    const std::size_t colon = body.find(':');
    if (colon == std::string_view::npos) continue;  // free-text comment
    const std::string_view key = trim(body.substr(0, colon));
    const std::string_view value = trim(body.substr(colon + 1));
    if (iequals(key, "rate_hz")) {
      double r = 0;
      if (parse_number(value, r) != NumberKind::value || !(r > 0))
        return fail(at_line(lines[i].number) + "rate_hz " + quote_field(value) + " is not a positive number");
      rate = r;
    } else if (iequals(key, "units")) {
      auto u = normalize_units(value);
      if (!u) return fail(at_line(lines[i].number) + "unknown units " + quote_field(value) + " (expected mm, cm or m)");
      units = *u;
    } else if (iequals(key, "first_frame")) {
      std::int64_t ff = 0;
      if (!parse_integer(value, ff))
        return fail(at_line(lines[i].number) + "first_frame " + quote_field(value) + " is not an integer");
      first_frame = ff;
    } else {
      rec.properties.emplace_back(std::string(key), std::string(value));
    }
  }
  if (i == lines.size()) return fail("no header row (frame,time,<name>_X,...) after the comment lines");

  // Header row.
  const Line& header = lines[i];
  if (!split_csv(header.text, storage, f)) return fail(at_line(header.number) + "unterminated quote");
  while (!f.empty() && f.back().empty()) f.pop_back();  // trailing commas
  std::size_t col = 0;
  bool has_frame = false, has_time = false;
  if (col < f.size() && iequals(f[col], "frame")) has_frame = true, ++col;
  if (col < f.size() && iequals(f[col], "time")) has_time = true, ++col;
  const std::size_t first_coord = col;
  if ((f.size() - first_coord) % 3 != 0)
    return fail(at_line(header.number) + "expected frame,time and then 3 columns per marker, found " +
                std::to_string(f.size()) + " columns");
  std::vector<std::string> labels;
  for (std::size_t j = first_coord; j < f.size(); j += 3) {
    static constexpr const char* suffix[3] = {"_X", "_Y", "_Z"};
    std::string base;
    for (std::size_t a = 0; a < 3; ++a) {
      const std::string_view c = f[j + a];
      if (c.size() < 2 || !iequals(c.substr(c.size() - 2), suffix[a]))
        return fail(at_line(header.number) + "column " + std::to_string(j + a + 1) + " " + quote_field(c) +
                    " should be <name>" + suffix[a]);
      const std::string n(c.substr(0, c.size() - 2));
      if (a == 0) base = n;
      else if (n != base)
        return fail(at_line(header.number) + "columns " + std::to_string(j + 1) + " to " + std::to_string(j + 3) +
                    " name different markers (" + quote_field(base) + " and " + quote_field(n) + ")");
    }
    labels.push_back(base);
  }
  const std::size_t markers = labels.size();
  if (markers == 0) return fail(at_line(header.number) + "no marker columns in the header row");
  const std::size_t expected_fields = f.size();

  std::size_t d = i + 1;
  const std::size_t end = data_end(lines, d);
  const std::size_t n_rows = end - d;
  if (n_rows == 0) return fail(at_line(header.number) + "no data rows after the header row");
  if (const std::size_t after = non_blank_after(lines, end); after > 0)
    rec.warnings.push_back("The blank line " + std::to_string(lines[end].number) + " ends the data; " +
                           std::to_string(after) + " non-blank lines after it were ignored.");

  rec.marker_names.assign(markers, std::string());
  rec.resize(n_rows, markers);
  std::vector<double> times;
  int time_decimals = 0;
  std::size_t partial = 0;
  std::int64_t prev = 0;
  bool warned_frames = false;
  for (std::size_t r = 0; r < n_rows; ++r) {
    const Line& line = lines[d + r];
    if (!split_csv(line.text, storage, f)) return fail(at_line(line.number) + "unterminated quote");
    const long last = last_non_blank(f);
    if (f.size() < expected_fields || last >= static_cast<long>(expected_fields))
      return fail(at_line(line.number) + "expected " + std::to_string(expected_fields) + " fields, found " +
                  std::to_string(f.size()));
    if (has_frame) {
      std::int64_t frame = 0;
      if (!parse_integer(f[0], frame))
        return fail(at_line(line.number) + "frame number " + quote_field(f[0]) + " is not an integer");
      if (r == 0) {
        if (first_frame && *first_frame != frame)
          rec.warnings.push_back("The comment first_frame " + std::to_string(*first_frame) +
                                 " disagrees with the first row's frame " + std::to_string(frame) +
                                 "; the frame column was used.");
        first_frame = frame;
      } else if (frame != prev + 1 && !warned_frames) {
        rec.warnings.push_back("Frame numbers are not consecutive (line " + std::to_string(line.number) + " has " +
                               std::to_string(frame) + " after " + std::to_string(prev) + ").");
        warned_frames = true;
      }
      prev = frame;
    }
    if (has_time) {
      double t = 0;
      if (parse_number(f[has_frame ? 1 : 0], t) != NumberKind::value)
        return fail(at_line(line.number) + "time " + quote_field(f[has_frame ? 1 : 0]) + " is not a number");
      times.push_back(t);
      time_decimals = std::max(time_decimals, decimals_of(f[has_frame ? 1 : 0]));
    }
    if (std::string e = read_samples(f, first_coord, r, rec, options, line.number, partial); !e.empty())
      return fail(e);
  }
  if (partial > 0)
    rec.warnings.push_back(std::to_string(partial) + " samples had only some of X, Y, Z and were read as gaps.");

  if (rate) {
    rec.rate_hz = *rate;
  } else if (const double r = has_time ? rate_from_times(times, time_decimals) : 0.0; r > 0) {
    rec.rate_hz = r;
    rec.warnings.push_back("There is no rate_hz comment; the rate " + number_text(r) +
                           " Hz was derived from the time column.");
  } else {
    return fail(at_line(header.number) + "no '# rate_hz: <Hz>' comment and no time column to derive the rate from");
  }
  if (units) {
    rec.units = *units;
  } else {
    rec.units = "mm";
    rec.warnings.push_back("There is no units comment; millimetres were assumed.");
  }
  rec.first_frame = first_frame.value_or(1);
  name_markers(rec, labels, header.number);
  return rec;
}

// RFC 4180: quote a field holding a comma, a quote or leading/trailing space; quotes are doubled.
void append_csv_field(std::string& out, std::string_view s) {
  const bool quote = s.find_first_of(",\"") != std::string_view::npos ||
                     (!s.empty() && (textio::is_space(s.front()) || textio::is_space(s.back())));
  if (!quote) {
    out.append(s);
    return;
  }
  out += '"';
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  out += '"';
}

std::string one_line(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c == '\n' || c == '\r') c = ' ';
  return out;
}

}  // namespace

Result<Recording> parse_csv(std::string_view text, const std::string& name, const ReadOptions& options) {
  using namespace textio;
  if (trim(text).empty()) return input_error(name + ": the file is empty");
  if (const std::size_t nul = find_nul(text); nul != std::string_view::npos)
    return input_error(name + ": binary data (a NUL byte at offset " + std::to_string(nul) +
                       "): not a CSV text file");
  text = strip_bom(text);
  const std::vector<Line> lines = split_lines(text);
  std::size_t i = 0;
  while (i < lines.size() && csv_blank(lines[i].text)) ++i;
  if (i == lines.size()) return input_error(name + ": the file holds only blank lines and commas");
  const std::string_view l = trim(lines[i].text);
  const std::string_view first = trim(l.substr(0, l.find(',')));
  if (iequals(first, "Trajectories") || iequals(first, "Devices")) return parse_nexus(lines, i, name, options);
  if (l.front() == '#' || iequals(first, "frame") || iequals(first, "time") ||
      (first.size() > 2 && iequals(first.substr(first.size() - 2), "_X")))
    return parse_plain(lines, i, name, options);
  return input_error(name + ": " + at_line(lines[i].number) +
                     "not a recognised CSV (expected a Vicon Nexus export starting with 'Trajectories' or a mocarc "
                     "plain CSV starting with '# rate_hz: ...' or 'frame,time,...')");
}

void format_csv(const Recording& rec, const std::function<void(std::string_view)>& write) {
  using namespace textio;
  const std::size_t nm = rec.n_markers();
  std::string out;
  out += "# mocarc plain CSV (spec/CSV.md)\n# rate_hz: " + number_text(rec.rate_hz) + "\n# units: " + rec.units +
         "\n# first_frame: " + std::to_string(rec.first_frame) + "\n";
  // Other properties travel as comments so that e.g. TRC -> CSV -> TRC keeps the TRC header fields.
  for (const auto& [k, v] : rec.properties) {
    const std::string key = one_line(k);
    if (key.empty() || key.find(':') != std::string::npos || iequals(key, "rate_hz") || iequals(key, "units") ||
        iequals(key, "first_frame"))
      continue;
    out += "# " + key + ": " + one_line(v) + "\n";
  }
  out += "frame,time";
  for (std::size_t m = 0; m < nm; ++m) {
    std::string n = one_line(rec.marker_names[m]);
    if (n.empty()) n = generated_name(m);
    for (const char* axis : {"_X", "_Y", "_Z"}) {
      out += ',';
      append_csv_field(out, n + axis);
    }
  }
  out += '\n';
  write_frame_rows(std::move(out), rec, ',', 0.0, write);
}

std::string format_csv(const Recording& rec) {
  return textio::joined([&](const auto& write) { format_csv(rec, write); });
}

}  // namespace mocarc
