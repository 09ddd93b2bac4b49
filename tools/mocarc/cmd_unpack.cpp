// mocarc unpack: decode an archive (whole, or some markers over a time range) to TRC, CSV or C3D.
#include <cmath>
#include <iostream>
#include <sstream>

#include "cli.hpp"
#include "mocarc/recording_io.hpp"
#include "mocarc/timing.hpp"

namespace mocarc::cli {

namespace {

struct UnpackArgs {
  std::string archive, output, markers;
  double from_s = 0, to_s = 0;
  bool force = false, json = false, sync = false;
};

int run_unpack(const UnpackArgs& a, const CLI::App& sub) {
  if (format_from_extension(a.output) == FileFormat::unknown)
    return fail(usage_error(a.output + ": unknown output type (use a .trc, .csv or .c3d name)"));
  if (Status st = check_output_path(a.output, a.force); !st) return fail(st.error());
  // FFTW's and OpenSSL's one-time set-up on the other core while the archive is opened (warm_up_async).
  auto warm_block = warm_up_async(0, 0, false, true);
  timing::Scope t_open("unpack: open archive");
  auto reader = ArchiveReader::open(a.archive);
  t_open.stop();
  if (!reader) return fail(reader.error());
  const ArchiveSummary& s = reader->summary();
  const bool dct = s.layout.scheme == kDefaultScheme;
  auto warm_last = warm_up_async(dct ? s.n_frames : 0, s.layout.block_frames, false, dct);
  DecodeSelection sel;
  if (sub.count("--markers") && a.markers.empty()) return fail(usage_error("--markers names no marker"));
  if (!a.markers.empty()) {
    auto m = parse_marker_list(a.markers, s.marker_names);
    if (!m) return fail(m.error());
    sel.markers = *m;
  }
  // --from/--to are seconds from the first stored frame; --to is exclusive. The first frame at or after t, at most
  // n_frames (computed in double first: a time far past the end, or infinity, is the end).
  const auto frame_at = [&](double t) {
    const double f = std::ceil(t * s.rate_hz - 1e-9);
    return f >= static_cast<double>(s.n_frames) ? s.n_frames : static_cast<std::size_t>(std::max(f, 0.0));
  };
  if (sub.count("--from")) {
    if (!(a.from_s >= 0)) return fail(usage_error("--from must be a number of seconds >= 0"));
    sel.frame_begin = frame_at(a.from_s);
  }
  if (sub.count("--to")) {
    if (!(a.to_s >= 0)) return fail(usage_error("--to must be a number of seconds >= 0"));
    sel.frame_end = frame_at(a.to_s);
  }
  if (sub.count("--from") && sub.count("--to") && !(a.to_s > a.from_s)) return fail(usage_error("--to must be after --from"));
  // A range that holds no frame is refused, not written as an empty recording. Frame f is at f / rate seconds.
  const std::size_t end = sel.frame_end.value_or(s.n_frames);
  if ((sub.count("--from") || sub.count("--to")) && end <= sel.frame_begin) {
    std::ostringstream m;
    m << a.archive << ": ";
    if (sel.frame_begin >= s.n_frames)
      m << "--from " << a.from_s << " s is after the recording's last frame (" << s.n_frames << " frames at "
        << s.rate_hz << " Hz, the last at " << (s.n_frames == 0 ? 0.0 : static_cast<double>(s.n_frames - 1) / s.rate_hz)
        << " s)";
    else
      m << "no frame lies in [" << a.from_s << " s, " << a.to_s << " s) at " << s.rate_hz << " Hz";
    return fail(usage_error(m.str()));
  }
  timing::Scope t_decode("unpack: decode");
  auto rec = reader->decode(sel);
  if (!rec) return fail(rec.error());
  t_decode.stop();
  timing::Scope t_write("unpack: write output");
  if (Status st = write_recording(*rec, a.output, a.sync); !st) return fail(st.error());
  t_write.stop();
  if (a.json) {
    Json j = {{"archive", a.archive}, {"output", a.output}, {"markers", rec->n_markers()}, {"frames", rec->n_frames},
              {"first_frame", rec->first_frame}, {"rate_hz", rec->rate_hz}, {"units", rec->units}};
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "unpacked " << a.archive << " -> " << a.output << ": " << rec->n_markers() << " markers x "
              << rec->n_frames << " frames from frame " << rec->first_frame << "\n";
  }
  return 0;
}

}  // namespace

void add_unpack(CLI::App& app, int& rc) {
  auto a = std::make_shared<UnpackArgs>();
  CLI::App* sub = app.add_subcommand("unpack", "Decode an archive to a recording (.trc, .csv, .c3d)");
  sub->add_option("ARCHIVE", a->archive, "archive to decode")->required();
  sub->add_option("-o,--output", a->output, "recording to write; its extension picks the format")->required();
  sub->add_option("--markers", a->markers, "only these markers, comma-separated names");
  sub->add_option("--from", a->from_s, "start time in seconds from the first frame");
  sub->add_option("--to", a->to_s, "end time in seconds from the first frame (exclusive)");
  sub->add_flag("-f,--force", a->force, "overwrite an existing output");
  // The archive is what must survive a crash (pack flushes it); an unpacked recording can be made again, so by
  // default it is only renamed into place, as gzip -d and tar x leave theirs (fsync of choreonet/14's 3.3 MB C3D:
  // 4.5-4.9 ms of a 41 ms unpack, strace -T).
  sub->add_flag("--sync", a->sync, "flush the output to disk before renaming it into place");
  sub->add_flag("--json", a->json, "print the result as JSON");
  sub->callback([a, sub, &rc] { rc = run_unpack(*a, *sub); });
}

}  // namespace mocarc::cli
