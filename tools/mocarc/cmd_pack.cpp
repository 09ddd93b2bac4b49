// mocarc pack: read a recording, encode it under the bound, write the archive through a temporary file that
// is re-opened and checked on every valid sample (pipeline.hpp), then renamed into place.
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <optional>
#include <iostream>
#include <thread>

#include <unistd.h>

#include "cli.hpp"
#include "mocarc/files.hpp"
#include "mocarc/recording_io.hpp"
#include "mocarc/timing.hpp"

namespace mocarc::cli {

namespace {

struct PackArgs {
  std::string input, output, scheme, select = "frequency";
  std::string max_error;
  double max_relative_error = 0;
  std::size_t window = 1024, overlap = 0;
  std::vector<std::string> meta;
  bool force = false, json = false, keep_zero = false;
  unsigned threads = 0;
};

// The input is read through a memory map (ReadOptions::map_file): if it shrinks meanwhile (another program
// truncates it), reading the lost pages raises SIGBUS. Reported as an input error naming the file (exit 3);
// nothing has been written yet.
char g_input_path[4096] = {0};
extern "C" void input_changed(int) {
  const char a[] = "mocarc: ", b[] = ": the file shrank or changed while it was read (SIGBUS)\n";
  [[maybe_unused]] ssize_t r = ::write(2, a, sizeof a - 1);
  r = ::write(2, g_input_path, std::strlen(g_input_path));
  r = ::write(2, b, sizeof b - 1);
  ::_exit(3);  // README "Exit codes": input unreadable or invalid
}

int run_pack(const PackArgs& a, const CLI::App& sub) {
  // Arguments first: nothing is read or written before they are all good.
  const bool study_opts = sub.count("--window") || sub.count("--overlap") || sub.count("--select");
  PackSettings s;
  s.scheme = a.scheme.empty() ? (study_opts ? std::string(kStudyScheme) : scheme_names().front()) : a.scheme;
  if (!find_scheme(s.scheme)) {
    std::string known;
    for (const auto& n : scheme_names()) known += " " + n;
    return fail(usage_error("unknown scheme '" + s.scheme + "' (known:" + known + ")"));
  }
  if (sub.count("--max-relative-error")) {
    if (!(a.max_relative_error > 0) || !std::isfinite(a.max_relative_error))
      return fail(usage_error("--max-relative-error must be a positive number"));
    s.target = {TargetKind::max_error_rate, a.max_relative_error};
  } else {
    auto mm = parse_length_mm(a.max_error.empty() ? "0.5" : a.max_error);
    if (!mm) return fail(mm.error());
    s.target = {TargetKind::max_abs_error, *mm};
  }
  if (a.window < 2) return fail(usage_error("--window must be at least 2"));
  if (a.overlap >= a.window) return fail(usage_error("--overlap must be smaller than --window"));
  s.window = a.window;
  s.overlap = a.overlap;
  s.select = a.select == "power" ? Selection::power : Selection::frequency;
  s.threads = a.threads ? a.threads : std::max(1u, std::thread::hardware_concurrency());
  s.writer = "mocarc " MOCARC_VERSION;
  for (const auto& kv : a.meta) {
    const auto eq = kv.find('=');
    if (eq == std::string::npos || eq == 0) return fail(usage_error("--meta '" + kv + "' is not KEY=VALUE"));
    const std::string key = kv.substr(0, eq);
    for (char c : key)
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.'))
        return fail(usage_error("--meta key '" + key + "' may use only letters, digits, '_', '-' and '.'"));
    // The container keeps one value per key: a second one would silently replace the first.
    for (const auto& [k, v] : s.metadata)
      if (k == key) return fail(usage_error("--meta " + key + " is given twice ('" + v + "' and '" + kv.substr(eq + 1) + "')"));
    s.metadata.emplace_back(key, kv.substr(eq + 1));
  }
  std::error_code ec;
  if (std::filesystem::equivalent(a.input, a.output, ec)) return fail(usage_error("the output must not be the input"));
  if (Status st = check_output_path(a.output, a.force); !st) return fail(st.error());

  // FFTW's and OpenSSL's one-time set-up on the other core while the input is read, then the last block's
  // transform while the channels are laid out (warm_up_async).
  const bool dct = s.scheme == kDefaultScheme;
  auto warm_block = warm_up_async(0, 0, dct, dct);
  ReadOptions ropt;
  ropt.zero_is_gap = !a.keep_zero;
  ropt.map_file = true;
  std::snprintf(g_input_path, sizeof g_input_path, "%s", a.input.c_str());
  std::signal(SIGBUS, input_changed);
  timing::Scope t_read("pack: read input");
  auto rec = read_recording(a.input, ropt);
  std::signal(SIGBUS, SIG_DFL);  // the map is gone
  if (!rec) return fail(rec.error());
  t_read.stop();
  auto warm_last = warm_up_async(dct ? rec->n_frames : 0, 0, dct, dct);

  const std::string tmp = temporary_path_for(a.output);
  std::optional<TemporaryFile> registered(std::in_place, tmp);  // removed if the process is interrupted (main.cpp)
  auto packed = pack_recording(*rec, tmp, s);
  if (!packed) return fail(Error{packed.error().kind, a.output + ": " + packed.error().message});
  timing::Scope t_commit("pack: commit (fsync, rename)");
  Status st = commit_temporary(tmp, a.output);
  t_commit.stop();
  registered.reset();
  if (!st) return fail(st.error());
  ArchiveSummary& summary = packed->summary;
  summary.file_bytes = std::filesystem::file_size(a.output, ec);
  const Comparison& cmp = packed->checked;

  Json j = summary_json(summary);
  j["input"] = a.input;
  j["output"] = a.output;
  j["checked"] = {{"max_abs_error_mm", cmp.max_abs_error_mm}, {"max_error_rate", cmp.max_error_rate}, {"gaps_identical", true}};
  j["encode_seconds"] = packed->encode_seconds;
  if (a.json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  const Json& z = j["sizes"];
  std::cout << "packed " << a.input << " -> " << a.output << "\n"
            << "  " << summary.marker_names.size() << " markers x " << summary.n_frames << " frames at "
            << summary.rate_hz << " Hz, " << summary.n_gap_samples << " missing samples kept as gaps\n"
            << "  scheme " << summary.layout.scheme << ", bound "
            << (s.target.kind == TargetKind::max_abs_error ? std::to_string(s.target.value) + " mm"
                                                            : "error rate " + std::to_string(s.target.value))
            << "\n  checked on every valid sample after decoding: max error " << cmp.max_abs_error_mm
            << " mm, max error rate " << cmp.max_error_rate << "\n"
            << "  " << summary.file_bytes << " bytes, " << z["bits_per_coordinate"].get<double>()
            << " bits per coordinate; size ratio " << z["size_ratio"].get<double>() << " of the "
            << summary.float32_bytes() << " float32 bytes\n"
            << "  study compression rate " << z["compression_rate"].get<double>() << " (" << summary.coefficients_kept
            << " coefficients kept)\n";
  return 0;
}

}  // namespace

void add_pack(CLI::App& app, int& rc) {
  auto a = std::make_shared<PackArgs>();
  CLI::App* sub = app.add_subcommand("pack", "Encode a recording (C3D, TRC, CSV) into an archive under an error bound");
  sub->add_option("INPUT", a->input, "recording to archive (.c3d, .trc, .csv)")->required();
  sub->add_option("-o,--output", a->output, "archive to write")->required();
  auto* me = sub->add_option("--max-error", a->max_error,
                             "bound on |error| of every coordinate: VALUE[mm|cm|m], a bare number is mm (default 0.5)");
  auto* mr = sub->add_option("--max-relative-error", a->max_relative_error,
                             "bound on the study's error rate (eq. 2) of every marker axis, e.g. 0.05");
  me->excludes(mr);
  sub->add_option("--scheme", a->scheme, "codec scheme (default mocarc-dct; study-fft is the study's method)");
  sub->add_option("--window", a->window, "study-fft: FFT window length in frames (default 1024)")
      ->check(whole_number());
  sub->add_option("--overlap", a->overlap, "study-fft: frames shared by consecutive windows (default 0: side by side)")
      ->check(whole_number());
  sub->add_option("--select", a->select, "study-fft: keep coefficients by power or by frequency (default frequency)")
      ->check(CLI::IsMember({"power", "frequency"}));
  sub->add_option("--meta", a->meta, "descriptive metadata KEY=VALUE (performer, piece, section, capture_system, rights, ...)");
  sub->add_option("--threads", a->threads, "encoder threads (default: all cores)");
  sub->add_flag("--keep-zero-samples", a->keep_zero, "treat exact (0,0,0) samples as data, not gaps");
  sub->add_flag("-f,--force", a->force, "overwrite an existing archive");
  sub->add_flag("--json", a->json, "print the result as JSON");
  sub->callback([a, sub, &rc] { rc = run_pack(*a, *sub); });
}

}  // namespace mocarc::cli
