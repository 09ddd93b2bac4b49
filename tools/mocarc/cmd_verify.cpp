// mocarc verify: decode everything and check every stored checksum and digest (like flac -t); with
// --against, re-measure the error against the original recording and check the bound.
// Several archives or folders may be given: one line per file, exit status the worst result.
#include <filesystem>
#include <fstream>
#include <iostream>

#include "cli.hpp"
#include "mocarc/format.hpp"
#include "mocarc/recording_io.hpp"

namespace mocarc::cli {

namespace {

namespace fs = std::filesystem;

struct VerifyArgs {
  std::vector<std::string> paths;
  std::string against;
  bool json = false;
};

bool has_hdf5_signature(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  char sig[8] = {};
  in.read(sig, 8);
  return in.gcount() == 8 && std::string(sig, 8) == std::string("\x89HDF\r\n\x1a\n", 8);
}

struct Outcome {
  std::string path;
  int code = 0;
  std::string message;
  Json detail;
};

Json checks_json(const std::vector<IntegrityCheck>& checks) {
  Json a = Json::array();
  for (const auto& c : checks) {
    Json j = {{"part", c.part}, {"check", c.check}, {"ok", c.ok}};
    if (!c.ok) j["message"] = c.message;
    a.push_back(j);
  }
  return a;
}

// The failed checks, one message each, joined; the file name is said once, at the start of the line.
std::string failures_text(const std::string& path, const std::vector<IntegrityCheck>& checks) {
  std::string text;
  for (const auto& c : checks) {
    if (c.ok) continue;
    std::string m = c.message;
    if (m.rfind(path + ": ", 0) == 0) m = m.substr(path.size() + 2);
    if (text.find(m) != std::string::npos) continue;
    text += (text.empty() ? "" : "; ") + m;
  }
  return text;
}

Outcome verify_one(const std::string& path, const std::string& against) {
  Outcome o{path, 0, "ok", Json::object()};
  auto reader = ArchiveReader::open(path);
  if (!reader) {
    o.message = reader.error().message;
    o.code = exit_code(reader.error());
    // Not there, or not HDF5 at all: unreadable input (3).
    if (!fs::exists(path) || !has_hdf5_signature(path)) return o;
    // A newer major version is refused as input (3), not reported as damage.
    if (auto v = peek_format_version(path); v) {
      const auto dot = v->find('.');
      if (dot != std::string::npos && dot > 0 && v->find_first_not_of("0123456789") == dot &&
          std::stoll(v->substr(0, std::min<std::size_t>(dot, 9))) > format::kVersionMajor)
        return o;
    }
    // Otherwise the per-object digests say whether the file is damaged (1) or intact but not a valid archive (3).
    const auto checks = ArchiveReader::check_file_digests(path);
    o.detail["checks"] = checks_json(checks);
    const std::string failed = failures_text(path, checks);
    if (!failed.empty()) {
      o.code = 1;
      std::string m = o.message.rfind(path + ": ", 0) == 0 ? o.message.substr(path.size() + 2) : o.message;
      o.message = path + ": " + failed + (failed.find(m) == std::string::npos ? "; " + m : "");
    }
    return o;
  }
  const ArchiveSummary& s = reader->summary();
  const auto checks = reader->check_all();
  o.detail["checks"] = checks_json(checks);
  const std::string failed = failures_text(path, checks);
  if (!failed.empty()) {
    o.code = 1;
    o.message = path + ": " + failed;
    return o;
  }
  const bool abs = s.target.kind == TargetKind::max_abs_error;
  o.detail["decoded"] = true;
  o.detail["target"] = {{"kind", abs ? "max_abs_error_mm" : "max_error_rate"}, {"value", s.target.value}};
  if (!against.empty()) {
    auto original = read_recording(against);
    if (!original) {
      o.code = exit_code(original.error());
      o.message = original.error().message;
      return o;
    }
    auto decoded = reader->decode();
    if (!decoded) {
      o.code = 1;
      o.message = decoded.error().message;
      return o;
    }
    const Comparison c = compare_recordings(*original, *decoded);
    o.detail["against"] = against;
    o.detail["measured"] = {{"max_abs_error_mm", c.max_abs_error_mm}, {"max_error_rate", c.max_error_rate},
                            {"gaps_identical", c.same_shape && c.same_gaps}};
    if (!c.same_shape || !c.same_gaps) {
      o.code = 1;
      o.message = path + ": does not match " + against + ": " + c.mismatch;
      return o;
    }
    if (original->source.sha256 != s.source.sha256)
      o.detail["note"] = "the original's SHA-256 differs from the one stored at pack time";
    const bool within = abs ? c.max_abs_error_mm <= s.target.value : c.max_error_rate <= s.target.value;
    std::ostringstream m;
    m << "max |error| " << c.max_abs_error_mm << " mm, max error rate " << c.max_error_rate << " against " << against;
    if (!within) {
      o.code = 1;
      o.message = path + ": bound exceeded: " + m.str();
      return o;
    }
    o.message = "ok, " + m.str();
  }
  return o;
}

int run_verify(const VerifyArgs& a) {
  std::vector<std::string> files;
  for (const auto& p : a.paths) {
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      std::vector<std::string> found;
      for (const auto& e : fs::recursive_directory_iterator(p, fs::directory_options::skip_permission_denied, ec))
        if (e.is_regular_file() && has_hdf5_signature(e.path())) found.push_back(e.path().string());
      std::sort(found.begin(), found.end());
      files.insert(files.end(), found.begin(), found.end());
    } else {
      files.push_back(p);
    }
  }
  if (files.empty()) return fail(usage_error("no archive found in the given folders"));
  if (!a.against.empty() && files.size() != 1) return fail(usage_error("--against needs exactly one archive"));
  int worst = 0;
  Json results = Json::array();
  for (const auto& f : files) {
    Outcome o = verify_one(f, a.against);
    worst = std::max(worst, o.code);
    if (a.json) {
      Json j = {{"path", f}, {"status", o.code == 0 ? "ok" : "failed"}, {"exit_code", o.code}, {"message", o.message}};
      j.update(o.detail);
      results.push_back(j);
    } else if (o.code == 0) {
      std::cout << f << ": " << o.message << "\n";
    } else {
      std::cout << f << ": FAILED: " << o.message << "\n";
    }
  }
  if (a.json) std::cout << (results.size() == 1 ? results[0] : results).dump(2) << "\n";
  return worst;
}

}  // namespace

void add_verify(CLI::App& app, int& rc) {
  auto a = std::make_shared<VerifyArgs>();
  CLI::App* sub = app.add_subcommand("verify", "Decode archives and check their checksums; with --against, re-measure the error");
  sub->add_option("ARCHIVE", a->paths, "archives or folders of archives")->required();
  sub->add_option("--against", a->against, "the original recording, to re-measure the error and check the bound");
  sub->add_flag("--json", a->json, "print as JSON");
  sub->callback([a, &rc] { rc = run_verify(*a); });
}

}  // namespace mocarc::cli
