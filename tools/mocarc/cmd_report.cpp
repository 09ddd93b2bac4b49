// mocarc report: one self-contained HTML page for an archive (metadata, animated wire-frame figure in the three
// planes, trajectories with power spectra, per-frame error, per-marker error table), optionally against the
// original recording. The page loads nothing from anywhere.
#include <filesystem>
#include <iostream>

#include "cli.hpp"
#include "mocarc/files.hpp"
#include "mocarc/recording_io.hpp"
#include "mocarc/report.hpp"

namespace mocarc::cli {

namespace {

struct ReportArgs {
  std::string archive, against, output;
  bool force = false;
};

int run_report(const ReportArgs& a) {
  if (Status st = check_output_path(a.output, a.force); !st) return fail(st.error());
  auto input = load_report_input(a.archive, a.against);
  if (!input) return fail(input.error());
  auto html = render_report_html(*input);
  if (!html) return fail(Error{html.error().kind, a.output + ": " + html.error().message});
  const auto* p = reinterpret_cast<const std::uint8_t*>(html->data());
  if (Status st = write_file_atomic(a.output, std::span<const std::uint8_t>(p, html->size())); !st) return fail(st.error());
  std::cout << "report " << a.archive << (a.against.empty() ? "" : " against " + a.against) << " -> " << a.output
            << " (" << html->size() << " bytes, " << input->rebuilt.n_markers() << " markers x "
            << input->rebuilt.n_frames << " frames)\n";
  return 0;
}

}  // namespace

Result<ReportInput> load_report_input(const std::string& archive, const std::string& against) {
  auto reader = ArchiveReader::open(archive);
  if (!reader) return reader.error();
  auto rebuilt = reader->decode();
  if (!rebuilt) return rebuilt.error();
  std::optional<Recording> original;
  if (!against.empty()) {
    auto orig = read_recording(against);
    if (!orig) return orig.error();
    const Comparison cmp = compare_recordings(*orig, *rebuilt);
    if (!cmp.same_shape)
      return input_error(against + ": does not match the archive " + archive + ": " + cmp.mismatch);
    original = std::move(*orig);
  }
  ArchiveSummary summary = reader->summary();
  std::error_code ec;
  if (!summary.file_bytes) summary.file_bytes = std::filesystem::file_size(archive, ec);
  return report_input_from_summary(summary, std::filesystem::path(archive).filename().string(), std::move(*rebuilt),
                                   std::move(original));
}

void add_report(CLI::App& app, int& rc) {
  auto a = std::make_shared<ReportArgs>();
  CLI::App* sub = app.add_subcommand("report", "Write a self-contained HTML page showing an archive (works offline)");
  sub->add_option("ARCHIVE", a->archive, "archive to show")->required();
  sub->add_option("--against", a->against, "original recording (.c3d, .trc, .csv) to show beside the rebuilt one");
  sub->add_option("-o,--output", a->output, "HTML page to write")->required();
  sub->add_flag("-f,--force", a->force, "overwrite an existing output");
  sub->callback([a, &rc] { rc = run_report(*a); });
}

}  // namespace mocarc::cli
