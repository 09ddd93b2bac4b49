// plot.cpp: the report's pictures as single SVG or PNG files, drawn with cairo so that text and antialiasing come
// from a well-kept library. Same data as the page (report_data.hpp), drawn once per request.
#include <cairo-svg.h>
#include <cairo.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "mocarc/files.hpp"
#include "mocarc/report.hpp"
#include "report/html_text.hpp"
#include "report/report_data.hpp"

namespace mocarc {
namespace {

struct Rgb {
  double r, g, b;
};
constexpr Rgb kOrig{0.122, 0.435, 0.706};
constexpr Rgb kRebuilt{0.910, 0.349, 0.047};
constexpr Rgb kInk{0.114, 0.141, 0.200};
constexpr Rgb kMuted{0.35, 0.38, 0.45};
constexpr Rgb kGrid{0.89, 0.905, 0.93};
const Rgb kSeries[] = {{0.122, 0.435, 0.706}, {0.910, 0.349, 0.047}, {0.173, 0.627, 0.173}, {0.839, 0.153, 0.157},
                       {0.580, 0.404, 0.741}, {0.549, 0.337, 0.294}, {0.890, 0.467, 0.761}, {0.498, 0.498, 0.498}};

void set(cairo_t* cr, Rgb c, double alpha = 1.0) { cairo_set_source_rgba(cr, c.r, c.g, c.b, alpha); }

std::string fmt(double v, int digits = 4) {
  std::string s;
  report::append_number(s, v, digits);
  return s;
}

// Selects the face text() draws in and returns the advance of s in it.
double text_width(cairo_t* cr, const std::string& s, double size = 12, bool bold = false) {
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  return e.x_advance;
}

enum class Align { left, centre, right };
void text(cairo_t* cr, double x, double y, const std::string& s, Align a = Align::left, double size = 12,
          bool bold = false) {
  const double w = text_width(cr, s, size, bold);
  const double dx = a == Align::left ? 0 : a == Align::centre ? -w / 2 : -w;
  cairo_move_to(cr, x + dx, y);
  cairo_show_text(cr, s.c_str());
}

std::vector<double> nice_ticks(double lo, double hi, int n) {
  std::vector<double> out;
  const double span = hi - lo;
  if (!(span > 0) || !std::isfinite(span)) return {lo};
  const double raw = span / n, p = std::pow(10.0, std::floor(std::log10(raw))), m = raw / p;
  const double step = (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
  for (double t = std::ceil(lo / step) * step; t <= hi + step * 1e-9; t += step)
    out.push_back(std::abs(t) < step * 1e-9 ? 0.0 : t);
  return out;
}

// A plotting box with linear (or log10 on y) scales.
struct Axes {
  double l, t, r, b;
  double x0, x1, y0, y1;
  bool log_y = false;
  double X(double v) const { return l + (v - x0) / (x1 - x0) * (r - l); }
  double Y(double v) const {
    const double w = log_y ? std::log10(v) : v;
    return b - (w - y0) / (y1 - y0) * (b - t);
  }
};

void draw_axes(cairo_t* cr, const Axes& ax, const std::string& xlab, const std::string& ylab) {
  cairo_set_line_width(cr, 1);
  set(cr, kGrid);
  const auto xt = nice_ticks(ax.x0, ax.x1, 8);
  std::vector<double> yt;
  if (ax.log_y) {  // whole decades only: "1e-0.5" helps nobody
    const double step = std::max(1.0, std::ceil((ax.y1 - ax.y0) / 8));
    for (double t = std::ceil(ax.y0); t <= ax.y1 + 1e-9; t += step) yt.push_back(t);
  } else {
    yt = nice_ticks(ax.y0, ax.y1, 5);
  }
  for (double t : xt) {
    cairo_move_to(cr, ax.X(t), ax.t);
    cairo_line_to(cr, ax.X(t), ax.b);
  }
  for (double t : yt) {
    const double y = ax.b - (t - ax.y0) / (ax.y1 - ax.y0) * (ax.b - ax.t);
    cairo_move_to(cr, ax.l, y);
    cairo_line_to(cr, ax.r, y);
  }
  cairo_stroke(cr);
  set(cr, kMuted);
  for (double t : xt) text(cr, ax.X(t), ax.b + 15, fmt(t), Align::centre, 11);
  for (double t : yt) {
    const double y = ax.b - (t - ax.y0) / (ax.y1 - ax.y0) * (ax.b - ax.t);
    text(cr, ax.l - 6, y + 4, ax.log_y ? "1e" + fmt(t, 3) : fmt(t), Align::right, 11);
  }
  text(cr, (ax.l + ax.r) / 2, ax.b + 32, xlab, Align::centre, 12);
  cairo_save(cr);
  cairo_translate(cr, 16, (ax.t + ax.b) / 2);
  cairo_rotate(cr, -M_PI / 2);
  text(cr, 0, 0, ylab, Align::centre, 12);
  cairo_restore(cr);
  cairo_rectangle(cr, ax.l, ax.t, ax.r - ax.l, ax.b - ax.t);
  cairo_stroke(cr);
}

void clip_to(cairo_t* cr, const Axes& ax) {
  cairo_save(cr);
  cairo_rectangle(cr, ax.l, ax.t, ax.r - ax.l, ax.b - ax.t);
  cairo_clip(cr);
}

// ---- wire-frame ----
// Extent of the valid markers over frames [f0, f1).
void figure_bounds(const Recording& rec, double lo[3], double hi[3], std::size_t f0 = 0,
                   std::size_t f1 = std::numeric_limits<std::size_t>::max()) {
  for (std::size_t f = f0; f < std::min(f1, rec.n_frames); ++f)
    for (std::size_t m = 0; m < rec.n_markers(); ++m) {
      if (!rec.is_valid(f, m)) continue;
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], rec.at(f, m, a));
        hi[a] = std::max(hi[a], rec.at(f, m, a));
      }
    }
}

void draw_figure(cairo_t* cr, const Recording& rec, const StickFigure& fig, std::size_t f, int h, int v,
                 const std::function<double(double)>& X, const std::function<double(double)>& Y, Rgb c,
                 bool underneath = false) {
  // The original goes underneath, wider and lighter, so both figures show where they agree.
  set(cr, c, underneath ? 0.5 : 0.9);
  cairo_set_line_width(cr, underneath ? 4.0 : 1.6);
  for (const auto& [a, b] : fig.links) {
    // A gap at either end: no segment.
    if (!rec.is_valid(f, a) || !rec.is_valid(f, b)) continue;
    cairo_move_to(cr, X(rec.at(f, a, h)), Y(rec.at(f, a, v)));
    cairo_line_to(cr, X(rec.at(f, b, h)), Y(rec.at(f, b, v)));
  }
  cairo_stroke(cr);
  const double radius = (fig.links.empty() ? 3.0 : 2.2) + (underneath ? 1.5 : 0.0);
  for (std::size_t m = 0; m < rec.n_markers(); ++m) {
    if (!rec.is_valid(f, m)) continue;
    cairo_new_sub_path(cr);
    cairo_arc(cr, X(rec.at(f, m, h)), Y(rec.at(f, m, v)), radius, 0, 2 * M_PI);
  }
  cairo_fill(cr);
}

void draw_wireframe(cairo_t* cr, const ReportInput& in, const PlotRequest& rq) {
  const Recording& rb = in.rebuilt;
  const Recording* orig = in.original ? &*in.original : nullptr;
  const auto fig = stick_figure_for(rb.marker_names);
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::numeric_limits<double>::infinity();
    hi[a] = -lo[a];
  }
  // The whole take's extent (the figure travels across a fixed floor), or with `follow` this frame's only.
  const std::size_t f0 = rq.follow ? rq.frame : 0, f1 = rq.follow ? rq.frame + 1 : rb.n_frames;
  figure_bounds(rb, lo, hi, f0, f1);
  if (orig) figure_bounds(*orig, lo, hi, f0, f1);
  for (int a = 0; a < 3; ++a) {
    if (!(hi[a] >= lo[a])) lo[a] = 0, hi[a] = 1;
    if (rq.follow) {  // a margin, so that the figure does not touch the frame
      const double m = std::max(50.0 / std::max(millimetres_per_unit(rb.units), 1e-9), 0.08 * (hi[a] - lo[a]));
      lo[a] -= m, hi[a] += m;
    }
  }

  std::vector<Plane> planes = rq.plane == Plane::all ? std::vector<Plane>{Plane::xy, Plane::yz, Plane::xz}
                                                     : std::vector<Plane>{rq.plane};
  const double top = 44, pad = 18;
  const double pw = static_cast<double>(rq.width) / static_cast<double>(planes.size());
  const double ph = rq.height - top - 30;
  const std::size_t f = rq.frame;
  set(cr, kInk);
  text(cr, 12, 22, !rq.title.empty() ? rq.title : in.title.empty() ? "Wire-frame figure" : in.title, Align::left, 15, true);
  set(cr, kMuted);
  text(cr, 12, 38,
       "frame " + std::to_string(rb.first_frame + static_cast<std::int64_t>(f)) + " · " +
           fmt(rb.rate_hz > 0 ? static_cast<double>(f) / rb.rate_hz : 0.0, 5) + " s" +
           (fig.marker_set.empty() ? " · points only" : " · " + fig.marker_set),
       Align::left, 11);
  for (std::size_t p = 0; p < planes.size(); ++p) {
    int h = 0, v = 1;
    report::plane_axes(planes[p], h, v);
    const double rh = hi[h] - lo[h] > 0 ? hi[h] - lo[h] : 1, rv = hi[v] - lo[v] > 0 ? hi[v] - lo[v] : 1;
    // Equal aspect ratio: one scale for both axes.
    const double s = std::min((pw - 2 * pad) / rh, (ph - 2 * pad) / rv);
    const double cx = static_cast<double>(p) * pw + pw / 2, cy = top + ph / 2;
    const double mh = (lo[h] + hi[h]) / 2, mv = (lo[v] + hi[v]) / 2;
    auto X = [&](double x) { return cx + (x - mh) * s; };
    auto Y = [&](double y) { return cy - (y - mv) * s; };
    set(cr, kGrid);
    cairo_set_line_width(cr, 1);
    cairo_rectangle(cr, static_cast<double>(p) * pw + 4, top, pw - 8, ph);
    cairo_stroke(cr);
    if (orig) draw_figure(cr, *orig, fig, f, h, v, X, Y, kOrig, true);
    draw_figure(cr, rb, fig, f, h, v, X, Y, kRebuilt);
    set(cr, kInk);
    text(cr, static_cast<double>(p) * pw + 10, top + 16, std::string(report::plane_name(planes[p])) + " plane",
         Align::left, 12, true);
    // Scale bar in the recording's units.
    const double want = 60.0 / s, pp = std::pow(10.0, std::floor(std::log10(want))), mm = want / pp;
    const double len = (mm < 2 ? 1 : mm < 5 ? 2 : 5) * pp;
    const double bx = static_cast<double>(p) * pw + 12, by = top + ph - 10;
    set(cr, kMuted);
    cairo_set_line_width(cr, 2);
    cairo_move_to(cr, bx, by);
    cairo_line_to(cr, bx + len * s, by);
    cairo_stroke(cr);
    text(cr, bx + len * s + 6, by + 4, fmt(len, 3) + " " + rb.units, Align::left, 11);
    text(cr, static_cast<double>(p) * pw + pw - 12, by + 4,
         std::string("→ ") + "XYZ"[h] + ", ↑ " + "XYZ"[v], Align::right, 11);
  }
  // Legend.
  double lx = 12;
  const double ly = rq.height - 10.0;
  auto legend = [&](Rgb c, const std::string& label) {
    set(cr, c);
    cairo_rectangle(cr, lx, ly - 6, 18, 3);
    cairo_fill(cr);
    set(cr, kMuted);
    text(cr, lx + 24, ly, label, Align::left, 11);
    lx += 34 + 7.0 * static_cast<double>(label.size());
  };
  if (orig) legend(kOrig, "original");
  legend(kRebuilt, "rebuilt from the archive");
}

// ---- trajectory and spectrum ----
void draw_trajectory(cairo_t* cr, const ReportInput& in, std::size_t m, const PlotRequest& rq) {
  const Recording& rb = in.rebuilt;
  const Recording* orig = in.original ? &*in.original : nullptr;
  const int axis = rq.axis;
  const double W = rq.width, H = rq.height;
  const std::string name = rb.marker_names[m] + " " + "XYZ"[axis];
  const double split = H * 0.56;
  Axes ta{70, 30, W - 16, split - 40, 0, 0, 0, 0};
  const auto columns = static_cast<std::size_t>(std::max(1.0, ta.r - ta.l));
  std::vector<std::pair<report::Envelope, Rgb>> envs;
  if (orig) envs.emplace_back(report::channel_envelope(*orig, m, axis, columns), kOrig);
  envs.emplace_back(report::channel_envelope(rb, m, axis, columns), kRebuilt);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& [e, c] : envs)
    for (std::size_t i = 0; i < e.lo.size(); ++i)
      if (e.has[i]) lo = std::min(lo, e.lo[i]), hi = std::max(hi, e.hi[i]);
  if (!(hi >= lo)) lo = 0, hi = 1;
  if (hi - lo < 1e-9) lo -= 0.5, hi += 0.5;
  const double dur = rb.rate_hz > 0 ? static_cast<double>(rb.n_frames) / rb.rate_hz : 1.0;
  ta.x1 = dur;
  ta.y0 = lo;
  ta.y1 = hi;
  set(cr, kInk);
  text(cr, ta.l, 20, rq.title.empty() ? name + " over time" : rq.title, Align::left, 14, true);
  draw_axes(cr, ta, "time (s)", std::string(1, "XYZ"[axis]) + " (" + rb.units + ")");
  clip_to(cr, ta);
  for (const auto& [e, c] : envs) {
    const bool underneath = orig && &e == &envs.front().first;  // the original, wider and lighter
    set(cr, c, underneath ? 0.5 : 1.0);
    cairo_set_line_width(cr, underneath ? 3.5 : 1.3);
    bool open = false;
    const double n = static_cast<double>(e.lo.size());
    for (std::size_t i = 0; i < e.lo.size(); ++i) {
      if (!e.has[i]) {  // a gap stays a gap
        open = false;
        continue;
      }
      const double x = ta.X((static_cast<double>(i) + 0.5) / n * dur);
      if (!open) cairo_move_to(cr, x, ta.Y(e.lo[i]));
      else cairo_line_to(cr, x, ta.Y(e.lo[i]));
      if (e.hi[i] != e.lo[i]) cairo_line_to(cr, x, ta.Y(e.hi[i]));
      open = true;
    }
    cairo_stroke(cr);
  }
  cairo_restore(cr);

  Axes sa{70, split + 22, W - 16, H - 40, 0, rb.rate_hz / 2, 0, 1, true};
  const auto bins = static_cast<std::size_t>(std::clamp(sa.r - sa.l, 16.0, 512.0));
  std::vector<std::pair<report::Spectrum, Rgb>> specs;
  if (orig) specs.emplace_back(report::channel_spectrum(*orig, m, axis, bins), kOrig);
  specs.emplace_back(report::channel_spectrum(rb, m, axis, bins), kRebuilt);
  double plo = std::numeric_limits<double>::infinity(), phi = -plo;
  for (const auto& [s, c] : specs)
    for (double p : s.power)
      if (p > 0) plo = std::min(plo, std::log10(p)), phi = std::max(phi, std::log10(p));
  if (!(phi >= plo)) plo = 0, phi = 1;
  plo = std::max(plo, phi - 12);  // twelve decades are more than any capture resolves
  sa.y0 = std::floor(plo);
  sa.y1 = std::ceil(phi) > sa.y0 ? std::ceil(phi) : sa.y0 + 1;
  set(cr, kInk);
  text(cr, sa.l, split + 12, "Power spectrum of " + name + " (mean removed, log scale)", Align::left, 14, true);
  draw_axes(cr, sa, "frequency (Hz)", "power (" + rb.units + "²)");
  clip_to(cr, sa);
  for (const auto& [s, c] : specs) {
    const bool underneath = orig && &s == &specs.front().first;
    set(cr, c, underneath ? 0.5 : 1.0);
    cairo_set_line_width(cr, underneath ? 3.0 : 1.3);
    bool open = false;
    for (std::size_t i = 0; i < s.power.size(); ++i) {
      if (!(s.power[i] > 0)) {
        open = false;
        continue;
      }
      const double y = sa.Y(std::max(s.power[i], std::pow(10.0, sa.y0)));
      if (!open) cairo_move_to(cr, sa.X(s.freq_hz[i]), y);
      else cairo_line_to(cr, sa.X(s.freq_hz[i]), y);
      open = true;
    }
    cairo_stroke(cr);
  }
  cairo_restore(cr);
}

// ---- per-frame error ----
void draw_frame_error(cairo_t* cr, const ReportInput& in, const PlotRequest& rq) {
  const Recording& rb = in.rebuilt;
  Axes ax{70, 34, rq.width - 16.0, rq.height - 42.0, 0, 1, 0, 1};
  const auto n_bars = static_cast<std::size_t>(std::max(1.0, ax.r - ax.l));
  const auto bars = report::error_bars(report::frame_errors(rb, *in.original), n_bars);
  double hi = 0;
  for (double v : bars.max) hi = std::max(hi, v);
  if (!(hi > 0)) hi = 1;
  const double limit = std::sqrt(3.0) * in.axis_bound;  // the largest 3-D error the per-axis bound allows
  const double dur = rb.rate_hz > 0 ? static_cast<double>(rb.n_frames) / rb.rate_hz : 1.0;
  ax.x1 = dur;
  ax.y1 = std::max(hi, limit) * 1.08;
  set(cr, kInk);
  text(cr, ax.l, 20, rq.title.empty() ? "Error per frame: mean over markers (solid), largest marker (light)" : rq.title,
       Align::left, 14, true);
  draw_axes(cr, ax, "time (s)", "3-D error (" + rb.units + ")");
  const double n = static_cast<double>(bars.mean.size()), bw = std::max(1.0, (ax.r - ax.l) / n);
  for (std::size_t i = 0; i < bars.mean.size(); ++i) {
    if (bars.mean[i] < 0) continue;  // no marker valid in both: no bar
    const double x = ax.l + static_cast<double>(i) / n * (ax.r - ax.l);
    set(cr, kRebuilt, 0.25);
    cairo_rectangle(cr, x, ax.Y(bars.max[i]), bw, ax.b - ax.Y(bars.max[i]));
    cairo_fill(cr);
    set(cr, kRebuilt);
    cairo_rectangle(cr, x, ax.Y(bars.mean[i]), bw, ax.b - ax.Y(bars.mean[i]));
    cairo_fill(cr);
  }
  if (limit > 0) {
    const double dash[] = {6, 4};
    set(cr, kInk, 0.8);
    cairo_set_line_width(cr, 1.2);
    cairo_set_dash(cr, dash, 2, 0);
    cairo_move_to(cr, ax.l, ax.Y(limit));
    cairo_line_to(cr, ax.r, ax.Y(limit));
    cairo_stroke(cr);
    cairo_set_dash(cr, nullptr, 0, 0);
    // The label under the line's left end, on a pale box so that the bars behind it do not hide it.
    const std::string label = "√3 × bound = " + fmt(limit, 4) + " " + rb.units + ": the largest 3-D error the per-axis bound allows";
    const double w = text_width(cr, label, 11);
    cairo_set_source_rgba(cr, 1, 1, 1, 0.85);
    cairo_rectangle(cr, ax.l + 4, ax.Y(limit) + 3, w + 8, 16);
    cairo_fill(cr);
    set(cr, kInk);
    text(cr, ax.l + 8, ax.Y(limit) + 15, label, Align::left, 11);
  }
}

// ---- error against coefficients kept ----
void draw_error_vs_coefficients(cairo_t* cr, const PlotRequest& rq) {
  double xlo = std::numeric_limits<double>::infinity(), xhi = -xlo, ylo = xlo, yhi = -xlo;
  for (const auto& s : rq.series)
    for (const auto& [x, y] : s.points) {
      if (!std::isfinite(x) || !std::isfinite(y) || (rq.log_y && y <= 0)) continue;
      xlo = std::min(xlo, x), xhi = std::max(xhi, x);
      const double w = rq.log_y ? std::log10(y) : y;
      ylo = std::min(ylo, w), yhi = std::max(yhi, w);
    }
  if (!(xhi >= xlo)) xlo = 0, xhi = 1, ylo = 0, yhi = 1;
  if (xlo > 0) xlo = 0;  // counts start at none kept
  if (xhi - xlo <= 0) xlo -= 0.5, xhi += 0.5;
  if (rq.log_y) ylo = std::floor(ylo), yhi = std::max(std::ceil(yhi), ylo + 1);
  else {
    ylo = std::min(0.0, ylo);
    if (yhi <= ylo) yhi = ylo + 1;
    yhi *= 1.05;
  }
  const double legend_w = 190;
  Axes ax{70, 34, rq.width - legend_w, rq.height - 42.0, xlo, xhi, ylo, yhi, rq.log_y};
  set(cr, kInk);
  text(cr, ax.l, 20, rq.title.empty() ? "Error against coefficients kept" : rq.title, Align::left, 14, true);
  draw_axes(cr, ax, rq.x_label, rq.y_label + (rq.log_y ? " (log scale)" : ""));
  for (std::size_t k = 0; k < rq.series.size(); ++k) {
    auto pts = rq.series[k].points;
    std::sort(pts.begin(), pts.end());
    const Rgb c = kSeries[k % (sizeof kSeries / sizeof kSeries[0])];
    clip_to(cr, ax);
    set(cr, c);
    cairo_set_line_width(cr, 1.6);
    bool open = false;
    for (const auto& [x, y] : pts) {
      if (!std::isfinite(x) || !std::isfinite(y) || (rq.log_y && y <= 0)) {
        open = false;
        continue;
      }
      if (!open) cairo_move_to(cr, ax.X(x), ax.Y(y));
      else cairo_line_to(cr, ax.X(x), ax.Y(y));
      open = true;
    }
    cairo_stroke(cr);
    for (const auto& [x, y] : pts) {
      if (!std::isfinite(x) || !std::isfinite(y) || (rq.log_y && y <= 0)) continue;
      cairo_new_sub_path(cr);
      cairo_arc(cr, ax.X(x), ax.Y(y), 2.5, 0, 2 * M_PI);
    }
    cairo_fill(cr);
    cairo_restore(cr);
    const double ly = ax.t + 10 + 18.0 * static_cast<double>(k);
    set(cr, c);
    cairo_rectangle(cr, ax.r + 14, ly - 5, 18, 3);
    cairo_fill(cr);
    set(cr, kInk);
    text(cr, ax.r + 38, ly, rq.series[k].label, Align::left, 11);
  }
}

Status validate(const ReportInput& in, const PlotRequest& rq, std::size_t* marker) {
  if (rq.width < 100 || rq.height < 100 || rq.width > 20000 || rq.height > 20000)
    return usage_error("the plot size " + std::to_string(rq.width) + "x" + std::to_string(rq.height) +
                       " is outside 100..20000 pixels");
  // The study's curves need no recording: `mocarc study` can pass an empty ReportInput.
  if (rq.kind == PlotKind::error_vs_coefficients) {
    if (rq.series.empty()) return usage_error("the error-vs-coefficients plot needs at least one series");
    return {};
  }
  std::string why;
  if (!recording_is_consistent(in.rebuilt, &why)) return input_error("the rebuilt recording is not consistent: " + why);
  if (in.original) MOCARC_TRY(report::check_comparable(in.rebuilt, *in.original));
  switch (rq.kind) {
    case PlotKind::wireframe:
      if (rq.frame >= in.rebuilt.n_frames)
        return usage_error("frame index " + std::to_string(rq.frame) + " is out of range: the recording has " +
                           std::to_string(in.rebuilt.n_frames) + " frames (indices 0.." +
                           std::to_string(in.rebuilt.n_frames ? in.rebuilt.n_frames - 1 : 0) + ")");
      break;
    case PlotKind::trajectory: {
      if (rq.axis < 0 || rq.axis > 2) return usage_error("the axis must be 0, 1 or 2 (X, Y or Z)");
      const auto m = report::find_marker(in.rebuilt.marker_names, rq.marker);
      if (!m) return usage_error("no marker named \"" + rq.marker + "\" in the recording (see mocarc inspect)");
      *marker = *m;
      break;
    }
    case PlotKind::frame_error:
      if (!in.original) return usage_error("the per-frame error plot needs the original recording (--against)");
      break;
    case PlotKind::error_vs_coefficients:
      if (rq.series.empty()) return usage_error("the error-vs-coefficients plot needs at least one series");
      break;
  }
  return {};
}

void draw(cairo_t* cr, const ReportInput& in, const PlotRequest& rq, std::size_t marker) {
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  switch (rq.kind) {
    case PlotKind::wireframe: draw_wireframe(cr, in, rq); break;
    case PlotKind::trajectory: draw_trajectory(cr, in, marker, rq); break;
    case PlotKind::frame_error: draw_frame_error(cr, in, rq); break;
    case PlotKind::error_vs_coefficients: draw_error_vs_coefficients(cr, rq); break;
  }
}

cairo_status_t append_bytes(void* closure, const unsigned char* data, unsigned int length) {
  static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
  return CAIRO_STATUS_SUCCESS;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

}  // namespace

Result<PlotKind> parse_plot_kind(std::string_view text) {
  const std::string t = lower(text);
  if (t == "wireframe" || t == "wire-frame") return PlotKind::wireframe;
  if (t == "trajectory") return PlotKind::trajectory;
  if (t == "frame-error" || t == "frame_error") return PlotKind::frame_error;
  if (t == "error-vs-coefficients" || t == "error_vs_coefficients") return PlotKind::error_vs_coefficients;
  return usage_error("unknown plot kind \"" + std::string(text) +
                     "\"; use wireframe, trajectory, frame-error or error-vs-coefficients");
}

Result<Plane> parse_plane(std::string_view text) {
  std::string t;
  for (char c : lower(text))
    if (c != '-' && c != '_') t += c;
  if (t == "xy") return Plane::xy;
  if (t == "yz") return Plane::yz;
  if (t == "xz") return Plane::xz;
  if (t == "all") return Plane::all;
  return usage_error("unknown plane \"" + std::string(text) + "\"; use xy, yz, xz or all");
}

Result<int> parse_axis(std::string_view text) {
  const std::string t = lower(text);
  if (t == "x" || t == "0") return 0;
  if (t == "y" || t == "1") return 1;
  if (t == "z" || t == "2") return 2;
  return usage_error("unknown axis \"" + std::string(text) + "\"; use x, y or z");
}

Result<std::string> render_plot_svg(const ReportInput& in, const PlotRequest& rq) {
  std::size_t marker = 0;
  MOCARC_TRY(validate(in, rq, &marker));
  std::string svg;
  cairo_surface_t* surface = cairo_svg_surface_create_for_stream(append_bytes, &svg, rq.width, rq.height);
  cairo_t* cr = cairo_create(surface);
  draw(cr, in, rq, marker);
  const cairo_status_t drawn = cairo_status(cr);
  cairo_destroy(cr);
  cairo_surface_finish(surface);  // flushes the document into `svg`
  const cairo_status_t finished = cairo_surface_status(surface);
  cairo_surface_destroy(surface);
  if (drawn != CAIRO_STATUS_SUCCESS || finished != CAIRO_STATUS_SUCCESS)
    return output_error(std::string("cairo could not draw the SVG: ") +
                        cairo_status_to_string(drawn != CAIRO_STATUS_SUCCESS ? drawn : finished));
  return svg;
}

Status write_plot_png(const ReportInput& in, const PlotRequest& rq, const std::string& path) {
  std::size_t marker = 0;
  MOCARC_TRY(validate(in, rq, &marker));
  cairo_surface_t* surface = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, rq.width, rq.height);
  cairo_t* cr = cairo_create(surface);
  draw(cr, in, rq, marker);
  const cairo_status_t drawn = cairo_status(cr);
  cairo_destroy(cr);
  std::string png;
  const cairo_status_t written =
      drawn == CAIRO_STATUS_SUCCESS ? cairo_surface_write_to_png_stream(surface, append_bytes, &png) : drawn;
  cairo_surface_destroy(surface);
  if (written != CAIRO_STATUS_SUCCESS)
    return output_error("cairo could not draw the PNG for " + path + ": " + cairo_status_to_string(written));
  return write_file_atomic(path, std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(png.data()), png.size()));
}

}  // namespace mocarc
