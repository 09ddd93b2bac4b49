// mocarc plot: the pictures of `mocarc report` as single PNG or SVG files (the output's extension decides).
#include <algorithm>
#include <filesystem>
#include <iostream>

#include "cli.hpp"
#include "mocarc/files.hpp"
#include "mocarc/report.hpp"

namespace mocarc::cli {

namespace {

struct PlotArgs {
  std::string archive, against, output, kind = "wireframe", marker, axis = "x", plane = "all", title;
  std::size_t frame = 0;
  int width = 1000, height = 600;
  bool force = false, follow = false;
};

std::string lower_extension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

int run_plot(const PlotArgs& a, const CLI::App& sub) {
  // Arguments first: nothing is read or written before they are all good.
  const std::string ext = lower_extension(a.output);
  if (ext != ".png" && ext != ".svg") return fail(usage_error(a.output + ": unknown picture type (use a .png or .svg name)"));
  PlotRequest rq;
  // "spectrum" is the trajectory picture (its power spectrum is drawn below it); "error" the per-frame error.
  std::string kind = a.kind;
  if (kind == "spectrum") kind = "trajectory";
  if (kind == "error") kind = "frame-error";
  auto k = parse_plot_kind(kind);
  if (k && *k == PlotKind::error_vs_coefficients)
    return fail(usage_error("the error-vs-coefficients curves come from a recording, not an archive: use mocarc study"));
  if (!k)  // the kinds --help lists (the library's message names error-vs-coefficients, which plot refuses)
    return fail(usage_error("unknown plot kind \"" + a.kind + "\"; use wireframe, trajectory, spectrum or error (frame-error)"));
  rq.kind = *k;
  auto plane = parse_plane(a.plane);
  if (!plane) return fail(plane.error());
  rq.plane = *plane;
  auto axis = parse_axis(a.axis);
  if (!axis) return fail(axis.error());
  rq.axis = *axis;
  rq.frame = a.frame;
  rq.follow = a.follow;
  rq.width = a.width;
  rq.height = a.height;
  rq.title = a.title;
  if (rq.kind == PlotKind::frame_error && a.against.empty())
    return fail(usage_error("--kind " + a.kind + " needs the original recording (--against ORIGINAL)"));
  if (Status st = check_output_path(a.output, a.force); !st) return fail(st.error());

  auto input = load_report_input(a.archive, a.against);
  if (!input) return fail(input.error());
  if (rq.kind == PlotKind::trajectory) {
    if (input->rebuilt.marker_names.empty()) return fail(input_error(a.archive + ": the archive holds no marker"));
    rq.marker = sub.count("--marker") ? a.marker : input->rebuilt.marker_names.front();
  }
  // The request's faults (a frame or marker the recording lacks) name the archive; a failed write names the output.
  const auto named = [&](const Error& e) {
    return e.kind == ErrorKind::output ? e : Error{e.kind, a.archive + ": " + e.message};
  };
  if (ext == ".svg") {
    auto svg = render_plot_svg(*input, rq);
    if (!svg) return fail(named(svg.error()));
    const auto* p = reinterpret_cast<const std::uint8_t*>(svg->data());
    if (Status st = write_file_atomic(a.output, std::span<const std::uint8_t>(p, svg->size())); !st) return fail(st.error());
  } else {
    if (Status st = write_plot_png(*input, rq, a.output); !st) return fail(named(st.error()));
  }
  std::cout << "plot " << kind;
  if (rq.kind == PlotKind::trajectory) std::cout << " of " << rq.marker << " " << "XYZ"[rq.axis];
  if (rq.kind == PlotKind::wireframe)
    std::cout << " at frame index " << rq.frame << " (frame number "
              << input->rebuilt.first_frame + static_cast<std::int64_t>(rq.frame) << "), plane " << a.plane;
  std::cout << " -> " << a.output << "\n";
  return 0;
}

}  // namespace

void add_plot(CLI::App& app, int& rc) {
  auto a = std::make_shared<PlotArgs>();
  CLI::App* sub = app.add_subcommand("plot", "Draw one picture of an archive as PNG or SVG (the extension decides)");
  sub->add_option("ARCHIVE", a->archive, "archive to draw")->required();
  sub->add_option("--against", a->against, "original recording to draw beside the rebuilt one");
  sub->add_option("--kind", a->kind,
                  "wireframe (default), trajectory, spectrum (= trajectory with its power spectrum), "
                  "error (= frame-error: per-frame error, needs --against)");
  sub->add_option("--marker", a->marker, "trajectory: marker name (default: the first marker)");
  sub->add_option("--axis", a->axis, "trajectory: x, y or z (default x)");
  sub->add_option("--frame", a->frame, "wireframe: frame index from 0 (default 0)")->check(whole_number());
  sub->add_option("--plane", a->plane, "wireframe: xy, yz, xz or all (default all)");
  sub->add_flag("--follow", a->follow, "wireframe: scale to the figure at this frame, not to the whole take");
  sub->add_option("--width", a->width, "width in pixels (PNG) or points (SVG), default 1000");
  sub->add_option("--height", a->height, "height, default 600");
  sub->add_option("--title", a->title, "heading (default: says what the plot is)");
  sub->add_option("-o,--output", a->output, "picture to write (.png or .svg)")->required();
  sub->add_flag("-f,--force", a->force, "overwrite an existing output");
  sub->callback([a, sub, &rc] { rc = run_plot(*a, *sub); });
}

}  // namespace mocarc::cli
