// html.cpp: the self-contained report page. The page is static HTML for what needs no drawing (metadata, facts)
// plus one inline JSON object with decimated, rounded data that the inline script draws on <canvas>.
#include <algorithm>
#include <cmath>
#include <string>

#include "mocarc/report.hpp"
#include "report/html_text.hpp"
#include "report/page_assets.hpp"
#include "report/report_data.hpp"

namespace mocarc {
namespace {

using report::append_html;
using report::append_int;
using report::append_json_string;
using report::append_number;

// Coordinates go into the page as integers of 0.1 mm: enough to see a figure, a third of the size of decimals.
double quanta_per_unit(const std::string& units) {
  const double mm = millimetres_per_unit(units);
  return 10.0 * (mm > 0 ? mm : 1.0);
}

void append_quantized(std::string& out, double v, double q) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  append_int(out, static_cast<std::int64_t>(std::llround(v * q)));
}

void append_animation(std::string& out, const Recording& rec, const std::vector<std::size_t>& frames, double q) {
  out += '[';
  bool first = true;
  for (std::size_t f : frames)
    for (std::size_t m = 0; m < rec.n_markers(); ++m)
      for (int a = 0; a < 3; ++a) {
        if (!first) out += ',';
        first = false;
        // A gap is null: the page leaves it out rather than drawing it at the origin.
        if (rec.is_valid(f, m)) append_quantized(out, rec.at(f, m, a), q);
        else out += "null";
      }
  out += ']';
}

void append_envelopes(std::string& out, const Recording& rec, std::size_t columns, double q) {
  out += '[';
  for (std::size_t c = 0; c < rec.n_channels(); ++c) {
    if (c) out += ',';
    const auto e = report::channel_envelope(rec, c / 3, static_cast<int>(c % 3), columns);
    out += '[';
    for (std::size_t i = 0; i < e.lo.size(); ++i) {
      if (i) out += ',';
      if (e.has[i]) {
        append_quantized(out, e.lo[i], q);
        out += ',';
        append_quantized(out, e.hi[i], q);
      } else {
        out += "null,null";
      }
    }
    out += ']';
  }
  out += ']';
}

// Spectra as log10 of the power in units^2, to 0.01: the page plots them on a log scale anyway.
void append_spectra(std::string& out, const Recording& rec, std::size_t bins, std::vector<double>* freq) {
  out += '[';
  for (std::size_t c = 0; c < rec.n_channels(); ++c) {
    if (c) out += ',';
    const auto s = report::channel_spectrum(rec, c / 3, static_cast<int>(c % 3), bins);
    if (freq && freq->empty()) *freq = s.freq_hz;
    out += '[';
    for (std::size_t i = 0; i < s.power.size(); ++i) {
      if (i) out += ',';
      if (s.power[i] > 0) append_number(out, std::round(std::log10(s.power[i]) * 100.0) / 100.0, 6);
      else out += "null";
    }
    out += ']';
  }
  out += ']';
}

void append_pairs_json(std::string& out, const std::vector<std::pair<std::string, std::string>>& kv) {
  out += '[';
  for (std::size_t i = 0; i < kv.size(); ++i) {
    if (i) out += ',';
    out += '[';
    append_json_string(out, kv[i].first);
    out += ',';
    append_json_string(out, kv[i].second);
    out += ']';
  }
  out += ']';
}

void append_kv_table(std::string& out, const char* id, const std::vector<std::pair<std::string, std::string>>& kv) {
  out += "<table class=\"kv\" id=\"";
  out += id;
  out += "\">";
  if (kv.empty()) out += "<tr><td class=\"none\">none</td></tr>";
  for (const auto& [k, v] : kv) {
    out += "<tr><th>";
    append_html(out, k);
    out += "</th><td>";
    append_html(out, v);
    out += "</td></tr>";
  }
  out += "</table>";
}

std::string format_number(double v, int digits) {
  if (std::isinf(v)) return v > 0 ? "∞" : "-∞";  // eq. 2 at a coordinate of exactly 0
  std::string s;
  append_number(s, v, digits);
  return s;
}

}  // namespace

Result<std::string> render_report_html(const ReportInput& in, const ReportLimits& limits) {
  const Recording& rb = in.rebuilt;
  std::string why;
  if (!recording_is_consistent(rb, &why)) return input_error("the rebuilt recording is not consistent: " + why);
  const Recording* orig = in.original ? &*in.original : nullptr;
  if (orig) {
    if (!recording_is_consistent(*orig, &why)) return input_error("the original recording is not consistent: " + why);
    MOCARC_TRY(report::check_comparable(rb, *orig));
  }

  const double q = quanta_per_unit(rb.units);
  const auto frames = report::strided_frames(rb.n_frames, limits.max_animation_frames);
  const auto figure = stick_figure_for(rb.marker_names);
  const double duration = rb.rate_hz > 0 ? static_cast<double>(rb.n_frames) / rb.rate_hz : 0.0;

  std::string j;
  j.reserve(1 << 20);
  j += "{\"title\":";
  append_json_string(j, in.title);
  j += ",\"units\":";
  append_json_string(j, rb.units);
  j += ",\"rate\":";
  append_number(j, rb.rate_hz, 10);
  j += ",\"first_frame\":";
  append_int(j, rb.first_frame);
  j += ",\"n_frames\":";
  append_int(j, static_cast<std::int64_t>(rb.n_frames));
  j += ",\"q\":";
  append_number(j, q, 10);
  j += ",\"markers\":[";
  for (std::size_t m = 0; m < rb.n_markers(); ++m) {
    if (m) j += ',';
    append_json_string(j, rb.marker_names[m]);
  }
  j += "],\"marker_set\":";
  append_json_string(j, figure.marker_set);
  j += ",\"links\":[";
  for (std::size_t i = 0; i < figure.links.size(); ++i) {
    if (i) j += ',';
    j += '[';
    append_int(j, static_cast<std::int64_t>(figure.links[i].first));
    j += ',';
    append_int(j, static_cast<std::int64_t>(figure.links[i].second));
    j += ']';
  }
  j += "],\"anim_frames\":[";
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (i) j += ',';
    append_int(j, static_cast<std::int64_t>(frames[i]));
  }
  j += "],\"anim\":{\"rebuilt\":";
  append_animation(j, rb, frames, q);
  j += ",\"original\":";
  if (orig) append_animation(j, *orig, frames, q);
  else j += "null";
  const std::size_t columns = std::max<std::size_t>(1, std::min(limits.trajectory_columns, rb.n_frames));
  j += "},\"traj\":{\"columns\":";
  append_int(j, static_cast<std::int64_t>(columns));
  j += ",\"rebuilt\":";
  append_envelopes(j, rb, columns, q);
  j += ",\"original\":";
  if (orig) append_envelopes(j, *orig, columns, q);
  else j += "null";
  std::vector<double> freq;
  j += "},\"spec\":{\"rebuilt\":";
  append_spectra(j, rb, limits.spectrum_bins, &freq);
  j += ",\"original\":";
  if (orig) append_spectra(j, *orig, limits.spectrum_bins, nullptr);
  else j += "null";
  j += ",\"freq\":[";
  for (std::size_t i = 0; i < freq.size(); ++i) {
    if (i) j += ',';
    append_number(j, freq[i], 5);
  }
  j += "]},\"errors\":";
  if (orig) {
    const auto bars = report::error_bars(report::frame_errors(rb, *orig), limits.error_bars);
    j += "{\"frames_per_bar\":";
    append_number(j, bars.frames_per_bar, 8);
    j += ",\"limit\":";  // sqrt(3) x the per-axis bound, 0 for an error-rate target
    append_number(j, std::sqrt(3.0) * in.axis_bound, 8);
    j += ",\"mean\":[";
    for (std::size_t i = 0; i < bars.mean.size(); ++i) {
      if (i) j += ',';
      if (bars.mean[i] < 0) j += "null";
      else append_number(j, bars.mean[i], 4);
    }
    j += "],\"max\":[";
    for (std::size_t i = 0; i < bars.max.size(); ++i) {
      if (i) j += ',';
      if (bars.max[i] < 0) j += "null";
      else append_number(j, bars.max[i], 4);
    }
    j += "]}";
  } else {
    j += "null";
  }

  // The per-marker table: computed here in full precision, so the page only shows and sorts it.
  std::vector<std::string> head;
  std::vector<std::vector<std::string>> rows;
  const std::string u = rb.units;
  if (orig) {
    head = {"#", "marker", "max |ΔX| (" + u + ")", "max |ΔY| (" + u + ")", "max |ΔZ| (" + u + ")",
            "max 3-D (" + u + ")", "RMS 3-D (" + u + ")", "rate X", "rate Y", "rate Z", "frames compared"};
    const auto cmp = report::compare_markers(rb, *orig);
    for (std::size_t m = 0; m < cmp.size(); ++m) {
      const auto& c = cmp[m];
      rows.push_back({std::to_string(m + 1), rb.marker_names[m], format_number(c.max_abs[0], 4),
                      format_number(c.max_abs[1], 4), format_number(c.max_abs[2], 4), format_number(c.max_3d, 4),
                      format_number(c.rms_3d, 4), format_number(c.rate[0], 3), format_number(c.rate[1], 3),
                      format_number(c.rate[2], 3), std::to_string(c.n_valid)});
    }
  } else if (!in.stored_errors.empty()) {
    head = {"#", "marker", "max |ΔX| (mm)", "max |ΔY| (mm)", "max |ΔZ| (mm)", "rate X", "rate Y", "rate Z"};
    for (std::size_t m = 0; m < in.stored_errors.size() && m < rb.n_markers(); ++m) {
      const auto& e = in.stored_errors[m];
      rows.push_back({std::to_string(m + 1), rb.marker_names[m], format_number(e.max_abs_error_mm[0], 4),
                      format_number(e.max_abs_error_mm[1], 4), format_number(e.max_abs_error_mm[2], 4),
                      format_number(e.error_rate[0], 3), format_number(e.error_rate[1], 3),
                      format_number(e.error_rate[2], 3)});
    }
  }
  j += ",\"table\":{\"source\":";
  append_json_string(j, orig ? "measured against the original" : (rows.empty() ? "" : "stored by the encoder"));
  j += ",\"head\":[";
  for (std::size_t i = 0; i < head.size(); ++i) {
    if (i) j += ',';
    append_json_string(j, head[i]);
  }
  j += "],\"rows\":[";
  for (std::size_t r = 0; r < rows.size(); ++r) {
    if (r) j += ',';
    j += '[';
    for (std::size_t i = 0; i < rows[r].size(); ++i) {
      if (i) j += ',';
      append_json_string(j, rows[r][i]);
    }
    j += ']';
  }
  j += "]},\"metadata\":";
  append_pairs_json(j, in.metadata);
  j += "}";

  // ---- The page ----
  std::string h;
  h.reserve(j.size() + 64 * 1024);
  h += "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n";
  // An empty data: icon keeps the browser from asking for favicon.ico; the CSP forbids any fetch at all.
  h += "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; "
       "style-src 'unsafe-inline'; script-src 'unsafe-inline'\">\n";
  h += "<link rel=\"icon\" href=\"data:,\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  h += "<title>";
  append_html(h, in.title.empty() ? std::string("mocarc report") : "mocarc report: " + in.title);
  h += "</title>\n<style>";
  h += report::kReportCss;
  h += "</style></head>\n<body data-ready=\"0\" data-errors=\"0\">\n<header><h1>";
  append_html(h, in.title.empty() ? std::string("mocarc report") : in.title);
  h += "</h1><p class=\"sub\">";
  std::string sub = std::to_string(rb.n_markers()) + " markers · " + std::to_string(rb.n_frames) + " frames · " +
                    format_number(rb.rate_hz, 6) + " Hz · " + format_number(duration, 5) + " s · units " + rb.units;
  sub += figure.marker_set.empty() ? " · marker set not recognised: points only"
                                   : " · stick figure: " + figure.marker_set + " (" +
                                         std::to_string(figure.links.size()) + " links)";
  sub += orig ? " · compared with the original" : " · no original given: rebuilt motion only";
  append_html(h, sub);
  h += "</p></header>\n<main>\n<section id=\"info\"><div><h2>Metadata</h2>";
  append_kv_table(h, "metadata", in.metadata);
  h += "</div><div><h2>Archive</h2>";
  append_kv_table(h, "facts", in.facts);
  h += "</div></section>\n";
  h += report::kReportBody;
  h += "\n<script id=\"report-data\" type=\"application/json\">";
  h += j;
  h += "</script>\n<script>";
  h += report::kReportJs;
  h += "</script>\n</body></html>\n";
  return h;
}

ReportInput report_input_from_summary(const ArchiveSummary& s, std::string title, Recording rebuilt,
                                      std::optional<Recording> original) {
  ReportInput in;
  in.title = std::move(title);
  in.metadata = s.metadata;
  auto add = [&](std::string k, std::string v) {
    if (!v.empty()) in.facts.emplace_back(std::move(k), std::move(v));
  };
  add("format version", s.format_version);
  add("writer", s.writer);
  add("created", s.created_utc);
  add("scheme", s.layout.scheme);
  add("target", s.target.kind == TargetKind::max_abs_error ? "max |error| ≤ " + format_number(s.target.value, 6) + " mm"
                                                            : "error rate ≤ " + format_number(s.target.value, 6));
  add("source file", s.source.file_name);
  add("source format", s.source.format);
  if (s.source.size_bytes) add("source size", std::to_string(s.source.size_bytes) + " bytes");
  add("source SHA-256", s.source.sha256);
  if (s.file_bytes) add("archive size", std::to_string(s.file_bytes) + " bytes");
  if (s.payload_bytes) add("coded payload", std::to_string(s.payload_bytes) + " bytes");
  if (s.float32_bytes() && s.file_bytes)
    add("archive / float32", format_number(static_cast<double>(s.file_bytes) / static_cast<double>(s.float32_bytes()), 4));
  if (s.coefficients_kept) {
    add("coefficients kept", std::to_string(s.coefficients_kept));
    if (s.valid_coordinates())
      add("compression rate (study)", format_number(static_cast<double>(s.coefficients_kept) /
                                                        static_cast<double>(s.valid_coordinates()), 4));
  }
  add("gap samples", std::to_string(s.n_gap_samples));
  if (!s.events.empty()) add("events", std::to_string(s.events.size()));
  in.stored_errors = s.errors;
  const double mm_per_unit = millimetres_per_unit(rebuilt.units);
  if (s.target.kind == TargetKind::max_abs_error && mm_per_unit > 0) in.axis_bound = s.target.value / mm_per_unit;
  in.rebuilt = std::move(rebuilt);
  in.original = std::move(original);
  return in;
}

}  // namespace mocarc
