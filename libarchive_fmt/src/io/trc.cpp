// trc.cpp: TRC reader and writer (FORMATS.md §2).
//
// Reading is tolerant in the ways real files need (§2.4: CRLF, trailing tabs, header counts that disagree with
// the rows, Frame# not starting at 1, unlabelled trailing markers) and strict where silently going on would lose
// or invent data (a row cut short, a field that is not a number). Oddities become Recording::warnings.
// Writing targets OpenSim's strict TRCFileAdapter (§2.2) with shortest round-trip numbers.
#include "mocarc/trc.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "io/text_util.hpp"

namespace mocarc {

namespace {

using textio::Line;
using textio::NumberKind;

constexpr const char* k_header_keys[8] = {"DataRate",     "CameraRate",         "NumFrames",    "NumMarkers",
                                          "Units",        "OrigDataRate",       "OrigDataStartFrame",
                                          "OrigNumFrames"};

std::string at_line(std::size_t line) { return "line " + std::to_string(line) + ": "; }

// The rest of line 1 after "PathFileType 4 (X/Y/Z)": the file name, which may contain spaces (§2.1).
std::string_view rest_after_words(std::string_view line, int words) {
  std::size_t i = 0;
  for (int w = 0; w < words; ++w) {
    while (i < line.size() && textio::is_space(line[i])) ++i;
    while (i < line.size() && !textio::is_space(line[i])) ++i;
  }
  return textio::trim(line.substr(std::min(i, line.size())));
}

// Index of the last non-empty field, or -1.
long last_non_blank(const std::vector<std::string_view>& f) {
  for (std::size_t j = f.size(); j-- > 0;)
    if (!f[j].empty()) return static_cast<long>(j);
  return -1;
}

// Names and tokens written into TRC must not hold tabs or line breaks (§2.2: tab-delimited labels).
std::string sanitize_token(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c == '\t' || c == '\n' || c == '\r') c = ' ';
  return std::string(textio::trim(out));
}

bool is_single_token(const std::string& s) {
  if (s.empty()) return false;
  return std::none_of(s.begin(), s.end(), [](char c) { return textio::is_space(c); });
}

}  // namespace

Result<Recording> parse_trc(std::string_view text, const std::string& name, const ReadOptions& options) {
  using namespace textio;
  auto fail = [&](const std::string& msg) { return input_error(name + ": " + msg); };

  if (trim(text).empty()) return fail("the file is empty");
  if (const std::size_t nul = find_nul(text); nul != std::string_view::npos)
    return fail("binary data (a NUL byte at offset " + std::to_string(nul) + "): not a TRC text file");
  text = strip_bom(text);
  const std::vector<Line> lines = split_lines(text);

  Recording rec;
  rec.source.format = "trc";
  std::size_t i = 0;
  while (i < lines.size() && is_blank(lines[i].text)) ++i;

  // Line 1: PathFileType<TAB>4<TAB>(X/Y/Z)<TAB><filename> (§2.1); some writers use spaces.
  {
    const std::string_view l1 = trim(lines[i].text);
    if (l1.substr(0, 12) != "PathFileType")
      return fail(at_line(lines[i].number) + "not a TRC file (it does not start with 'PathFileType')");
    const auto words = split_words(l1);
    if (words.size() > 1) rec.properties.emplace_back("trc.PathFileType", std::string(words[1]));
    if (words.size() > 2) rec.properties.emplace_back("trc.PathFileType.axes", std::string(words[2]));
    rec.properties.emplace_back("trc.FileName", std::string(rest_after_words(l1, 3)));
  }
  if (i + 4 >= lines.size())
    return fail("the file ends at line " + std::to_string(lines.back().number) +
                ", inside the header (a TRC has 5 header lines before the data, FORMATS.md §2.1)");

  // Lines 2 and 3: keys and values, matched by name. Neither holds spaces, and some files pad with several
  // tabs (OpenSim drops empty tokens, §2.2), so both are split on runs of white space.
  const Line& key_line = lines[i + 1];
  const Line& value_line = lines[i + 2];
  const auto keys = split_words(key_line.text);
  const auto values = split_words(value_line.text);
  bool any_known_key = false;
  for (auto k : keys)
    for (const char* known : k_header_keys) any_known_key = any_known_key || iequals(k, known);
  if (!any_known_key)
    return fail(at_line(key_line.number) +
                "expected the TRC header keys (DataRate, CameraRate, NumFrames, NumMarkers, Units, ...)");
  if (keys.size() != values.size())
    rec.warnings.push_back("Line " + std::to_string(key_line.number) + " has " + std::to_string(keys.size()) +
                           " header keys but line " + std::to_string(value_line.number) + " has " +
                           std::to_string(values.size()) + " values; they were paired in order.");
  std::map<std::string, std::string> header;  // canonical key name -> value
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const std::string value = k < values.size() ? std::string(values[k]) : std::string();
    std::string key(keys[k]);
    for (const char* known : k_header_keys)
      if (iequals(key, known)) key = known;
    rec.properties.emplace_back("trc." + key, value);
    header.emplace(key, value);
  }
  auto header_value = [&](const char* key) -> const std::string* {
    auto it = header.find(key);
    return it == header.end() || it->second.empty() ? nullptr : &it->second;
  };

  bool have_rate = false;
  if (const std::string* v = header_value("DataRate")) {
    double r = 0;
    if (parse_number(*v, r) != NumberKind::value || !(r > 0))
      return fail(at_line(value_line.number) + "DataRate " + quote_field(*v) + " is not a positive number");
    rec.rate_hz = r;
    have_rate = true;
  }
  if (const std::string* v = header_value("Units")) {
    auto u = normalize_units(*v);
    if (!u) return fail(at_line(value_line.number) + "unknown units " + quote_field(*v) + " (expected mm, cm or m)");
    rec.units = *u;
  } else {
    rec.units = "mm";
    rec.warnings.push_back("The header has no Units; millimetres were assumed (as BTK does).");
  }

  // Line 4: Frame#, Time, then one name every 3 columns (names may contain spaces; tab-delimited, §2.2).
  const Line& label_line = lines[i + 3];
  std::vector<std::string_view> f;
  split_fields(label_line.text, '\t', f);
  if (f.size() < 2 || !iequals(f[0], "Frame#") || !iequals(f[1], "Time"))
    rec.warnings.push_back("Line " + std::to_string(label_line.number) +
                           " does not start with the columns Frame# and Time.");
  std::vector<std::string> labels;
  {
    bool aligned = true;
    for (std::size_t j = 2; j < f.size(); ++j)
      if (!f[j].empty() && (j - 2) % 3 != 0) aligned = false;
    if (aligned) {
      const long last = last_non_blank(f);
      const std::size_t slots = last >= 2 ? static_cast<std::size_t>(last - 2) / 3 + 1 : 0;
      for (std::size_t k = 0; k < slots; ++k) labels.emplace_back(f[2 + 3 * k]);
    } else {
      for (std::size_t j = 2; j < f.size(); ++j)
        if (!f[j].empty()) labels.emplace_back(f[j]);
      rec.warnings.push_back("The marker names on line " + std::to_string(label_line.number) +
                             " are not 3 columns apart; they were taken in order.");
    }
  }

  // Line 5: X1 Y1 Z1 X2 ... If it is missing (the data starts at once), say so and read it as data.
  std::size_t d = i + 4;
  std::size_t xyz_slots = 0;
  {
    const auto tokens = split_words(lines[d].text);
    if (!tokens.empty() && (tokens[0][0] == 'X' || tokens[0][0] == 'x')) {
      xyz_slots = tokens.size() / 3;
      ++d;
    } else if (!tokens.empty()) {
      rec.warnings.push_back("Line " + std::to_string(lines[d].number) +
                             " is not the X1 Y1 Z1 ... coordinate line; it was read as data.");
    }
  }
  const std::size_t labelled = std::max(labels.size(), xyz_slots);

  // Data rows: leading blank lines are skipped; an empty line ends the data (OpenSim, §2.2).
  while (d < lines.size() && is_blank(lines[d].text)) ++d;
  std::size_t end = d;
  while (end < lines.size() && !is_blank(lines[end].text)) ++end;
  {
    std::size_t ignored = 0;
    for (std::size_t j = end; j < lines.size(); ++j) ignored += is_blank(lines[j].text) ? 0 : 1;
    if (ignored > 0)
      rec.warnings.push_back("The blank line " + std::to_string(lines[end].number) + " ends the data (as in OpenSim); " +
                             std::to_string(ignored) + " non-blank lines after it were ignored.");
  }
  const std::size_t n_rows = end - d;
  if (n_rows == 0) return fail("no data rows after the header (the file ends at line " +
                               std::to_string(lines.back().number) + ")");

  // Pass 1: check every row's length and find how many markers the rows hold. A row must cover the labelled
  // markers (fewer fields = a row cut short, rejected). Data beyond them, in whole X/Y/Z triples, are markers
  // without a label (Motion Analysis writes those, e.g. BTKData Gait.trc); trailing blank fields are fine.
  const std::size_t expected_fields = 2 + 3 * labelled;
  std::size_t markers = labelled;
  for (std::size_t r = d; r < end; ++r) {
    split_fields(lines[r].text, '\t', f);
    if (f.size() < expected_fields)
      return fail(at_line(lines[r].number) + "expected " + std::to_string(expected_fields) + " fields, found " +
                  std::to_string(f.size()));
    const long last = last_non_blank(f);
    if (last >= static_cast<long>(expected_fields)) {
      const std::size_t slot = static_cast<std::size_t>(last - 2) / 3;
      const std::size_t need = 2 + 3 * (slot + 1);
      if (f.size() < need)
        return fail(at_line(lines[r].number) + "expected " + std::to_string(expected_fields) +
                    " fields (or 3 more per extra marker), found " + std::to_string(f.size()));
      markers = std::max(markers, slot + 1);
    }
  }
  if (markers == 0)
    return fail(at_line(label_line.number) + "no markers: the label line names none and the rows hold no coordinates");

  // Pass 2: values. Sized from the rows actually present, never from the header's NumFrames.
  rec.marker_names.assign(markers, std::string());
  rec.resize(n_rows, markers);
  std::vector<double> times(n_rows);
  std::size_t partial = 0;
  std::int64_t prev_frame = 0;
  bool warned_frames = false;
  std::string first_time_text;
  int time_decimals = 0;
  for (std::size_t r = 0; r < n_rows; ++r) {
    const Line& line = lines[d + r];
    split_fields(line.text, '\t', f);
    std::int64_t frame = 0;
    if (!parse_integer(f[0], frame))
      return fail(at_line(line.number) + "frame number " + quote_field(f[0]) + " is not an integer");
    if (parse_number(f[1], times[r]) != NumberKind::value)
      return fail(at_line(line.number) + "time " + quote_field(f[1]) + " is not a number");
    time_decimals = std::max(time_decimals, decimals_of(f[1]));
    if (r == 0) {
      rec.first_frame = frame;
      first_time_text = std::string(f[1]);
    } else if (frame != prev_frame + 1 && !warned_frames) {
      rec.warnings.push_back("Frame numbers are not consecutive (line " + std::to_string(line.number) + " has " +
                             std::to_string(frame) + " after " + std::to_string(prev_frame) +
                             "); frames are counted from the first row's Frame#.");
      warned_frames = true;
    }
    prev_frame = frame;
    for (std::size_t m = 0; m < markers; ++m) {
      const std::size_t base = 2 + 3 * m;
      if (base + 2 >= f.size()) break;  // a shorter row: the remaining (unlabelled) markers are gaps
      double v[3];
      int present = 0;
      for (int a = 0; a < 3; ++a) {
        const NumberKind k = parse_number(f[base + a], v[a]);
        if (k == NumberKind::invalid)
          return fail(at_line(line.number) + "field " + std::to_string(base + a + 1) + " " + quote_field(f[base + a]) +
                      " is not a number");
        present += k == NumberKind::value ? 1 : 0;
      }
      if (present != 3) {  // a sample with any blank/NaN component is a gap (§2.1, OpenSim)
        partial += present > 0 ? 1 : 0;
        continue;
      }
      if (options.zero_is_gap && v[0] == 0 && v[1] == 0 && v[2] == 0) continue;
      for (int a = 0; a < 3; ++a) rec.at(r, m, a) = v[a];
      rec.valid[r * markers + m] = 1;
    }
  }
  if (partial > 0)
    rec.warnings.push_back(std::to_string(partial) +
                           " samples had only some of X, Y, Z and were read as gaps.");

  // Rate: DataRate, else from the Time column.
  if (!have_rate) {
    const double rate = rate_from_times(times, time_decimals);
    if (!(rate > 0))
      return fail(at_line(value_line.number) + "no DataRate in the header, and the Time column cannot give one");
    rec.rate_hz = rate;
    rec.warnings.push_back("The header has no DataRate; the rate " + number_text(rate) +
                           " Hz was derived from the Time column.");
  }
  // Time of the first row: kept when it is not 0 so that the writer can restore the offset.
  if (times.front() != 0.0) rec.properties.emplace_back("trc.first_time", first_time_text);
  for (std::size_t r = 0; r < n_rows; ++r) {
    const double expected = times.front() + static_cast<double>(r) / rec.rate_hz;
    if (std::fabs(times[r] - expected) > 0.5 / rec.rate_hz) {
      rec.warnings.push_back("The Time column disagrees with the rate at line " + std::to_string(lines[d + r].number) +
                             " (" + number_text(times[r]) + " s, expected " + number_text(expected) + " s).");
      break;
    }
  }

  // Names: empty ones get generated names; duplicates are kept verbatim (§2.4).
  std::size_t unnamed = 0;
  for (std::size_t m = 0; m < markers; ++m) {
    if (m < labels.size() && !labels[m].empty()) {
      rec.marker_names[m] = labels[m];
    } else {
      rec.marker_names[m] = generated_name(m);
      ++unnamed;
    }
  }
  if (unnamed > 0)
    rec.warnings.push_back(std::to_string(unnamed) + " of " + std::to_string(markers) +
                           " markers have no name on line " + std::to_string(label_line.number) +
                           " and were named unnamed_<k> (k = marker position from 1).");
  {
    std::map<std::string, std::size_t> count;
    for (const auto& n : rec.marker_names) ++count[n];
    for (const auto& [n, c] : count)
      if (c > 1)
        rec.warnings.push_back("The marker name '" + n + "' is used by " + std::to_string(c) + " markers; kept as is.");
  }

  // Header counts versus the rows: the rows win (§2.4).
  if (const std::string* v = header_value("NumFrames")) {
    std::int64_t h = 0;
    if (!parse_integer(*v, h) || h != static_cast<std::int64_t>(n_rows))
      rec.warnings.push_back("The header says NumFrames " + *v + " but the file has " + std::to_string(n_rows) +
                             " data rows; the rows were used.");
  }
  if (const std::string* v = header_value("NumMarkers")) {
    std::int64_t h = 0;
    if (!parse_integer(*v, h) || h != static_cast<std::int64_t>(markers))
      rec.warnings.push_back("The header says NumMarkers " + *v + " but the rows hold " + std::to_string(markers) +
                             " markers (" + std::to_string(labels.size()) + " named on line " +
                             std::to_string(label_line.number) + "); the rows were used.");
  }
  if (xyz_slots != 0 && xyz_slots != labels.size())
    rec.warnings.push_back("Line " + std::to_string(label_line.number) + " names " + std::to_string(labels.size()) +
                           " markers but the coordinate line has " + std::to_string(xyz_slots) + " X/Y/Z triples.");
  return rec;
}

void format_trc(const Recording& rec, const std::function<void(std::string_view)>& write) {
  using namespace textio;
  const std::size_t nm = rec.n_markers();
  const std::size_t nf = rec.n_frames;
  const std::string rate = number_text(rec.rate_hz);
  // A stored header value is reused only if it is one token (it must not break the tab-separated line).
  auto stored = [&](const char* key, const std::string& fallback) {
    const std::string* v = rec.find_property(std::string("trc.") + key);
    return v && is_single_token(*v) ? *v : fallback;
  };
  std::string file_name;
  if (const std::string* v = rec.find_property("trc.FileName")) file_name = sanitize_token(*v);
  if (file_name.empty()) file_name = sanitize_token(rec.source.file_name);
  if (file_name.empty()) file_name = "mocarc.trc";
  double first_time = 0.0;
  if (const std::string* v = rec.find_property("trc.first_time"))
    if (parse_number(*v, first_time) != NumberKind::value) first_time = 0.0;

  std::string out;
  out += "PathFileType\t4\t(X/Y/Z)\t" + file_name + "\n";
  // §2.2: exactly these 8 keys; counts from the data; CameraRate/OrigDataRate default to DataRate,
  // OrigNumFrames to the row count. OrigDataStartFrame defaults to first_frame (OpenSim writes 0; first_frame
  // is what the frame numbers of this file start at, so it keeps Time = (f - OrigDataStartFrame)/rate true).
  out += "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n";
  out += rate + "\t" + stored("CameraRate", rate) + "\t" + std::to_string(nf) + "\t" + std::to_string(nm) + "\t" +
         rec.units + "\t" + stored("OrigDataRate", rate) + "\t" +
         stored("OrigDataStartFrame", std::to_string(rec.first_frame)) + "\t" +
         stored("OrigNumFrames", std::to_string(nf)) + "\n";
  out += "Frame#\tTime";
  for (std::size_t m = 0; m < nm; ++m) {
    std::string n = sanitize_token(rec.marker_names[m]);
    if (n.empty()) n = generated_name(m);
    out += "\t" + n;
    if (m + 1 < nm) out += "\t\t";
  }
  out += "\n\t";
  for (std::size_t m = 1; m <= nm; ++m) {
    const std::string k = std::to_string(m);
    out += "\tX" + k + "\tY" + k + "\tZ" + k;
  }
  out += "\n\n";
  write_frame_rows(std::move(out), rec, '\t', first_time, write);  // a gap is three empty fields (§2.1)
}

std::string format_trc(const Recording& rec) {
  return textio::joined([&](const auto& write) { format_trc(rec, write); });
}

}  // namespace mocarc
