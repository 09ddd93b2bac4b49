#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string_view>
#include <vector>

#include "cli.hpp"
#include "mocarc/format.hpp"

namespace mocarc::cli {

namespace fs = std::filesystem;

int exit_code(const Error& e) { return static_cast<int>(e.kind); }

int fail(const Error& e) {
  std::cerr << "mocarc: " << e.message << "\n";
  return exit_code(e);
}

Status check_output_path(const std::string& path, bool force) {
  std::error_code ec;
  if (fs::exists(path, ec)) {
    // a folder is refused as such, with or without --force (which could not replace it)
    if (fs::is_directory(path, ec)) return output_error(path + ": is a directory");
    if (!force) return output_error(path + ": already exists; not overwritten (use --force to replace it)");
  }
  fs::path dir = fs::path(path).parent_path();
  if (!dir.empty() && !fs::is_directory(dir, ec)) return output_error(path + ": folder " + dir.string() + " does not exist");
  return {};
}

const CLI::Validator& whole_number() {
  static const CLI::Validator v(
      [](std::string& text) -> std::string {
        const bool digits = !text.empty() && std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
        return digits ? std::string() : "must be a whole number >= 0, not '" + text + "'";
      },
      "N");
  return v;
}

Result<double> parse_length_mm(const std::string& text) {
  double v = 0;
  const char* b = text.data();
  const char* e = b + text.size();
  auto [p, ec] = std::from_chars(b, e, v);
  if (ec != std::errc() || p == b) return usage_error("'" + text + "' is not a length (examples: 0.5, 0.5mm, 1cm, 0.001m)");
  const std::string unit(p, e);
  double scale = 0;
  if (unit.empty() || unit == "mm") scale = 1;
  else if (unit == "cm") scale = 10;
  else if (unit == "m") scale = 1000;
  else return usage_error("'" + text + "': unknown unit '" + unit + "' (use mm, cm or m)");
  const double mm = v * scale;
  if (!(mm > 0) || !std::isfinite(mm)) return usage_error("'" + text + "': the error bound must be a positive length");
  return mm;
}

Result<std::vector<std::size_t>> parse_marker_list(const std::string& list, const std::vector<std::string>& names) {
  std::vector<std::size_t> out;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    bool found = false;
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == item) {
        out.push_back(i);
        found = true;
        break;
      }
    if (!found) return usage_error("no marker named '" + item + "' in the archive (see mocarc inspect)");
  }
  if (out.empty()) return usage_error("--markers names no marker");
  return out;
}

static Json params_json(const Params& params) {
  Json j = Json::object();
  for (const auto& [k, v] : params) std::visit([&](const auto& x) { j[k] = x; }, v);
  return j;
}

Json summary_json(const ArchiveSummary& s) {
  Json j;
  j["format_version"] = s.format_version;
  j["writer"] = s.writer;
  j["created"] = s.created_utc;
  j["hdf5_version"] = s.hdf5_version;
  Json meta = Json::object();
  for (const auto& [k, v] : s.metadata) meta[k] = v;
  j["metadata"] = meta;
  j["source"] = {{"file_name", s.source.file_name}, {"format", s.source.format},
                 {"sha256", s.source.sha256}, {"size_bytes", s.source.size_bytes}};
  j["recording"] = {{"markers", s.marker_names.size()}, {"frames", s.n_frames}, {"rate_hz", s.rate_hz},
                    {"duration_s", s.rate_hz > 0 ? static_cast<double>(s.n_frames) / s.rate_hz : 0.0},
                    {"units", s.units}, {"first_frame", s.first_frame}, {"gap_samples", s.n_gap_samples}};
  Json scheme = {{"name", s.layout.scheme}, {"block_frames", s.layout.block_frames}, {"blocks", s.layout.n_blocks}};
  scheme["params"] = params_json(s.layout.params);
  j["scheme"] = scheme;
  j["target"] = {{"kind", s.target.kind == TargetKind::max_abs_error ? "max_abs_error_mm" : "max_error_rate"},
                 {"value", s.target.value}};
  double worst_mm = 0, worst_rate = 0;
  Json markers = Json::array();
  for (std::size_t m = 0; m < s.marker_names.size(); ++m) {
    const MarkerErrors& e = s.errors[m];
    markers.push_back({{"name", s.marker_names[m]},
                       {"max_abs_error_mm", {e.max_abs_error_mm[0], e.max_abs_error_mm[1], e.max_abs_error_mm[2]}},
                       {"error_rate", {e.error_rate[0], e.error_rate[1], e.error_rate[2]}}});
    for (int a = 0; a < 3; ++a) {
      worst_mm = std::max(worst_mm, e.max_abs_error_mm[a]);
      worst_rate = std::max(worst_rate, e.error_rate[a]);
    }
  }
  const std::uint64_t valid = s.valid_coordinates();
  j["achieved"] = {{"max_abs_error_mm", worst_mm}, {"max_error_rate", worst_rate}};
  j["sizes"] = {{"archive_bytes", s.file_bytes},
                {"payload_bytes", s.payload_bytes},
                {"float32_bytes", s.float32_bytes()},
                {"size_ratio", s.float32_bytes() ? static_cast<double>(s.file_bytes) / static_cast<double>(s.float32_bytes()) : 0.0},
                {"bits_per_coordinate", valid ? 8.0 * static_cast<double>(s.file_bytes) / static_cast<double>(valid) : 0.0},
                {"coefficients_kept", s.coefficients_kept},
                {"valid_coordinates", valid},
                {"compression_rate", valid ? static_cast<double>(s.coefficients_kept) / static_cast<double>(valid) : 0.0}};
  j["markers"] = markers;
  Json props = Json::object();
  for (const auto& [k, v] : s.properties) props[k] = v;
  j["properties"] = props;
  Json events = Json::array();
  for (const auto& e : s.events) events.push_back({{"label", e.label}, {"context", e.context}, {"time_s", e.time_s}, {"source", e.source}});
  j["events"] = events;
  j["attachments"] = s.attachment_names;
  j["warnings"] = s.warnings;
  return j;
}

static std::string fmt(double v, int prec = 4) {
  std::ostringstream o;
  o.precision(prec);
  o << v;
  return o.str();
}

std::string summary_text(const ArchiveSummary& s) {
  const Json j = summary_json(s);
  std::ostringstream o;
  o << "format        mocarc " << s.format_version << " (written by " << s.writer << ", " << s.created_utc << ")\n";
  o << "source        " << s.source.file_name << " (" << s.source.format << ", " << s.source.size_bytes
    << " bytes, sha256 " << s.source.sha256.substr(0, 16) << "...)\n";
  for (const auto& [k, v] : s.metadata) o << "meta          " << k << " = " << v << "\n";
  o << "recording     " << s.marker_names.size() << " markers, " << s.n_frames << " frames at " << s.rate_hz << " Hz ("
    << fmt(j["recording"]["duration_s"].get<double>()) << " s), units " << s.units << ", first frame " << s.first_frame
    << ", " << s.n_gap_samples << " missing samples\n";
  o << "scheme        " << s.layout.scheme;
  for (const auto& [k, v] : s.layout.params) {
    o << " " << k << "=";
    std::visit([&](const auto& x) { o << x; }, v);
  }
  o << "\n";
  if (s.target.kind == TargetKind::max_abs_error)
    o << "bound         max |error| <= " << s.target.value << " mm on every valid sample\n";
  else
    o << "bound         study error rate (eq. 2) <= " << s.target.value << " per marker axis\n";
  o << "achieved      max |error| " << fmt(j["achieved"]["max_abs_error_mm"].get<double>()) << " mm, max error rate "
    << fmt(j["achieved"]["max_error_rate"].get<double>()) << "\n";
  const Json& z = j["sizes"];
  o << "size          " << s.file_bytes << " bytes archive (" << s.payload_bytes << " coefficient bytes) vs "
    << s.float32_bytes() << " bytes float32: ratio " << fmt(z["size_ratio"].get<double>()) << ", "
    << fmt(z["bits_per_coordinate"].get<double>()) << " bits per coordinate\n";
  o << "study rate    " << s.coefficients_kept << " coefficients kept / " << s.valid_coordinates()
    << " samples = " << fmt(z["compression_rate"].get<double>()) << "\n";
  if (!s.events.empty()) o << "events        " << s.events.size() << "\n";
  if (!s.attachment_names.empty()) {
    o << "attachments  ";
    for (const auto& a : s.attachment_names) o << " " << a;
    o << "\n";
  }
  for (const auto& w : s.warnings) o << "warning       " << w << "\n";
  // One row per marker in columns: the names padded to the longest, each number right-aligned to the widest
  // of the table (an error-rate target's errors reach hundreds of mm), two spaces between, so a column reads down.
  const auto cell = [](const char* format, double v) {
    char b[32];
    std::snprintf(b, sizeof b, format, v);
    return std::string(b);
  };
  std::size_t name_w = 6, num_w = 6;
  std::vector<std::array<std::string, 6>> cells(s.marker_names.size());
  for (std::size_t m = 0; m < s.marker_names.size(); ++m) {
    name_w = std::max(name_w, s.marker_names[m].size());
    for (int a = 0; a < 3; ++a) {
      cells[m][a] = cell("%.4f", s.errors[m].max_abs_error_mm[a]);
      cells[m][3 + a] = cell("%.2e", s.errors[m].error_rate[a]);
      num_w = std::max({num_w, cells[m][a].size(), cells[m][3 + a].size()});
    }
  }
  const auto row = [&](std::string_view name, const std::array<std::string, 6>& c) {
    o << "  " << name << std::string(name_w - std::min(name_w, name.size()), ' ');
    for (int i = 0; i < 6; ++i) {
      if (i == 3) o << "  |";
      o << std::string(2 + num_w - std::min(num_w, c[i].size()), ' ') << c[i];
    }
    o << "\n";
  };
  o << "markers (max |error| mm x y z | study error rate, eq. 2, x y z):\n";
  row("marker", {"x", "y", "z", "x", "y", "z"});
  for (std::size_t m = 0; m < s.marker_names.size(); ++m) row(s.marker_names[m], cells[m]);
  return o.str();
}

}  // namespace mocarc::cli
