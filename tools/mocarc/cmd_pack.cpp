// mocarc pack: read a recording, encode it under the bound, write the archive through a temporary file,
// re-open that file and check the bound on every valid sample with the decoder unpack uses, then rename.
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <thread>

#include "cli.hpp"
#include "mocarc/c3d.hpp"
#include "mocarc/files.hpp"
#include "mocarc/recording_io.hpp"

namespace mocarc::cli {

namespace {

struct PackArgs {
  std::string input, output, scheme, select;
  std::string max_error;
  double max_relative_error = 0;
  std::size_t window = 1024, overlap = 0;
  std::vector<std::string> meta;
  bool force = false, json = false, keep_zero = false;
  unsigned threads = 0;
};

// The temporary file of a pack in progress, removed if the process is interrupted (SIGINT/SIGTERM).
std::string g_tmp_path;
extern "C" void remove_tmp_and_exit(int sig) {
  if (!g_tmp_path.empty()) ::unlink(g_tmp_path.c_str());
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

int run_pack(const PackArgs& a, const CLI::App& sub) {
  const auto t0 = std::chrono::steady_clock::now();
  // Arguments first: nothing is read or written before they are all good.
  const bool study_opts = sub.count("--window") || sub.count("--overlap") || sub.count("--select");
  std::string scheme_name = a.scheme.empty() ? (study_opts ? std::string(kStudyScheme) : scheme_names().front()) : a.scheme;
  const Scheme* scheme = find_scheme(scheme_name);
  if (!scheme) {
    std::string known;
    for (const auto& n : scheme_names()) known += " " + n;
    return fail(usage_error("unknown scheme '" + scheme_name + "' (known:" + known + ")"));
  }
  UserTarget target;
  if (sub.count("--max-relative-error")) {
    if (!(a.max_relative_error > 0) || !std::isfinite(a.max_relative_error))
      return fail(usage_error("--max-relative-error must be a positive number"));
    target = {TargetKind::max_error_rate, a.max_relative_error};
  } else {
    auto mm = parse_length_mm(a.max_error.empty() ? "0.5" : a.max_error);
    if (!mm) return fail(mm.error());
    target = {TargetKind::max_abs_error, *mm};
  }
  if (a.window < 2) return fail(usage_error("--window must be at least 2"));
  if (a.overlap >= a.window) return fail(usage_error("--overlap must be smaller than --window"));
  Metadata meta;
  for (const auto& kv : a.meta) {
    const auto eq = kv.find('=');
    if (eq == std::string::npos || eq == 0) return fail(usage_error("--meta '" + kv + "' is not KEY=VALUE"));
    const std::string key = kv.substr(0, eq);
    for (char c : key)
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.'))
        return fail(usage_error("--meta key '" + key + "' may use only letters, digits, '_', '-' and '.'"));
    meta.emplace_back(key, kv.substr(eq + 1));
  }
  if (std::filesystem::path(a.input) == std::filesystem::path(a.output))
    return fail(usage_error("the output must not be the input"));
  if (Status st = check_output_path(a.output, a.force); !st) return fail(st.error());

  ReadOptions ropt;
  ropt.zero_is_gap = !a.keep_zero;
  auto rec = read_recording(a.input, ropt);
  if (!rec) return fail(rec.error());

  // The codec works in the recording's units; the user's bound is in mm. A C3D with integer storage is
  // re-quantised when unpacked to C3D, so that rounding is taken off the bound first.
  EncodeOptions eo;
  eo.window = a.window;
  eo.overlap = a.overlap;
  eo.select = a.select == "power" ? Selection::power : Selection::frequency;
  eo.threads = a.threads ? a.threads : std::max(1u, std::thread::hardware_concurrency());
  const double mm_per_unit = millimetres_per_unit(rec->units);
  if (target.kind == TargetKind::max_abs_error) {
    const double bound_units = target.value / mm_per_unit - c3d_write_rounding(*rec);
    if (!(bound_units > 0))
      return fail(usage_error(a.input + ": the bound " + std::to_string(target.value) +
                              " mm is finer than the file's own integer resolution"));
    eo.target = {TargetKind::max_abs_error, bound_units};
  } else {
    eo.target = {TargetKind::max_error_rate, target.value};
  }
  const ChannelSet channels = channels_from_recording(*rec);
  auto encoded = scheme->encode(channels, eo);
  if (!encoded) return fail(Error{encoded.error().kind, a.input + ": " + encoded.error().message});

  ArchiveWriteInfo info;
  info.target = target;
  info.metadata = meta;
  info.writer = "mocarc " MOCARC_VERSION;
  const std::string tmp = temporary_path_for(a.output);
  g_tmp_path = tmp;
  std::signal(SIGINT, remove_tmp_and_exit);
  std::signal(SIGTERM, remove_tmp_and_exit);
  auto cleanup = [&](const Error& e) {
    std::remove(tmp.c_str());
    g_tmp_path.clear();
    return fail(e);
  };
  if (Status st = write_archive(tmp, *rec, *encoded, info); !st)
    return cleanup(Error{st.error().kind, a.output + ": " + st.error().message});

  // The promise: decode the file just written, as unpack does, and check every valid sample.
  auto reader = ArchiveReader::open(tmp);
  if (!reader) return cleanup(verification_error(a.output + ": the archive just written cannot be read back: " + reader.error().message));
  auto decoded = reader->decode();
  if (!decoded) return cleanup(verification_error(a.output + ": the archive just written cannot be decoded: " + decoded.error().message));
  const Comparison cmp = compare_recordings(*rec, *decoded);
  if (!cmp.same_shape || !cmp.same_gaps) return cleanup(verification_error(a.output + ": decoded archive differs: " + cmp.mismatch));
  const double allowed_mm = target.kind == TargetKind::max_abs_error
                                ? target.value - c3d_write_rounding(*rec) * mm_per_unit : INFINITY;
  const bool bound_ok = target.kind == TargetKind::max_abs_error ? cmp.max_abs_error_mm <= allowed_mm
                                                                  : cmp.max_error_rate <= target.value;
  if (!bound_ok)
    return cleanup(verification_error(a.output + ": the decoded archive exceeds the bound (max error " +
                                      std::to_string(cmp.max_abs_error_mm) + " mm, rate " +
                                      std::to_string(cmp.max_error_rate) + "); nothing written"));
  ArchiveSummary summary = reader->summary();
  reader = input_error("");  // close the file before renaming it
  if (Status st = commit_temporary(tmp, a.output); !st) {
    g_tmp_path.clear();
    return fail(st.error());
  }
  g_tmp_path.clear();
  std::error_code ec;
  summary.file_bytes = std::filesystem::file_size(a.output, ec);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  Json j = summary_json(summary);
  j["input"] = a.input;
  j["output"] = a.output;
  j["checked"] = {{"max_abs_error_mm", cmp.max_abs_error_mm}, {"max_error_rate", cmp.max_error_rate}, {"gaps_identical", true}};
  j["seconds"] = seconds;
  if (a.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    const Json& z = j["sizes"];
    std::cout << "packed " << a.input << " -> " << a.output << " in " << seconds << " s\n"
              << "  " << summary.marker_names.size() << " markers x " << summary.n_frames << " frames at "
              << summary.rate_hz << " Hz, " << summary.n_gap_samples << " missing samples kept as gaps\n"
              << "  scheme " << summary.layout.scheme << ", bound "
              << (target.kind == TargetKind::max_abs_error ? std::to_string(target.value) + " mm"
                                                           : "error rate " + std::to_string(target.value))
              << "; checked on every valid sample: max error " << cmp.max_abs_error_mm << " mm, max error rate "
              << cmp.max_error_rate << "\n"
              << "  " << summary.file_bytes << " bytes (" << z["bits_per_coordinate"].get<double>()
              << " bits per coordinate; size ratio " << z["size_ratio"].get<double>() << " of float32 "
              << summary.float32_bytes() << " bytes)\n"
              << "  study compression rate " << z["compression_rate"].get<double>() << " (" << summary.coefficients_kept
              << " coefficients kept)\n";
  }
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
  sub->add_option("--window", a->window, "study-fft: FFT window length in frames (default 1024)");
  sub->add_option("--overlap", a->overlap, "study-fft: frames shared by consecutive windows (default 0: side by side)");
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
