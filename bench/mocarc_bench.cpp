// mocarc_bench: codec size and speed on the dance recordings of ../shared/data (bench/README.md).
// Runs, in one process and on the same channels: mocarc's schemes (mocarc-dct, study-fft when compiled in),
// the second-order prediction baseline of the issue, ZFP fixed-accuracy (1D per channel and 2D frames x
// channels) and zstd -19 on float32. Single-threaded; timings are the best of --repeat runs.
#include <malloc.h>
#include <zfp.h>
#include <zstd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "mocarc/codec.hpp"
#include "mocarc/recording_io.hpp"

namespace {

using namespace mocarc;
using Clock = std::chrono::steady_clock;

const char* kDanceFiles[] = {
    "choreonet/14.c3d",        "choreonet/15.c3d",        "choreonet/ll_lb_06_2.c3d", "choreonet/mm_hez_03_1.c3d",
    "choreonet/mm_tg_03_1.c3d", "mocaprecovery/85_02.c3d", "mocaprecovery/85_12.c3d",  "c3dorg/Dance1.c3d",
    "btkdata/ballet_reduced.trc"};

struct Outcome {
  bool ok = false;
  std::string note;
  std::size_t bytes = 0;
  double max_err = 0;  // in the recording's units
  double enc_s = 0, dec_s = 0;
};

// A method encodes cs under `bound` and returns bytes and the decoded channels (channel-major).
struct Coded {
  std::size_t bytes = 0;
  std::vector<double> decoded;
  std::string error;
};
using Method = std::function<Coded(const ChannelSet&, double bound, double& enc_s, double& dec_s)>;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Gaps hold anything; the baselines want finite numbers there: hold the last valid value (first valid before).
std::vector<double> filled(const ChannelSet& cs) {
  std::vector<double> x = cs.x;
  for (std::size_t c = 0; c < cs.n_channels; ++c) {
    double last = 0;
    bool any = false;
    for (std::size_t f = 0; f < cs.n_frames; ++f)
      if (cs.is_valid(c, f)) {
        last = cs.value(c, f);
        any = true;
        break;
      }
    for (std::size_t f = 0; f < cs.n_frames; ++f) {
      double& v = x[c * cs.n_frames + f];
      if (cs.is_valid(c, f)) last = v;
      else v = any ? last : 0.0;
    }
  }
  return x;
}

unsigned g_threads = 1;  // --threads: mocarc's schemes only (the other methods are single-threaded)

Coded run_scheme(const Scheme& s, const ChannelSet& cs, double bound, double& enc_s, double& dec_s) {
  Coded out;
  EncodeOptions o;
  o.target = {TargetKind::max_abs_error, bound};
  o.threads = g_threads;
  // As pack encodes: errors measured on the encoder's own reconstruction, the bound checked after decoding (the
  // max err column is measured on the decode below, by the decoder unpack uses).
  o.check_by_decoding = false;
  o.keep_decoded = false;
  auto t0 = Clock::now();
  auto enc = s.encode(cs, o);
  enc_s = seconds_since(t0);
  if (!enc) {
    out.error = enc.error().message;
    return out;
  }
  for (const auto& seg : enc->segments) out.bytes += seg.size();
  out.decoded.assign(cs.x.size(), 0.0);  // every method decodes into an output made before its clock starts
  t0 = Clock::now();
  const Status dec = decode_all(s, *enc, out.decoded, g_threads);
  dec_s = seconds_since(t0);
  if (!dec) out.error = dec.error().message;
  return out;
}

// The baseline: x^_n = 2 x'_{n-1} - x'_{n-2} on reconstructed values, residual quantised with step
// 2*bound (so |error| <= bound), int32 stream of all channels (channel-major) through zstd -19. Gaps code 0.
Coded run_second_order(const ChannelSet& cs, double bound, double& enc_s, double& dec_s) {
  Coded out;
  const double step = 2 * bound;
  const std::size_t nf = cs.n_frames;
  auto t0 = Clock::now();
  std::vector<std::int32_t> q(cs.x.size());
  for (std::size_t c = 0; c < cs.n_channels; ++c) {
    double r1 = 0, r2 = 0;  // x'_{n-1}, x'_{n-2}
    for (std::size_t f = 0; f < nf; ++f) {
      const double p = f >= 2 ? 2 * r1 - r2 : (f == 1 ? r1 : 0.0);
      double rec = p;
      std::int32_t k = 0;
      if (cs.is_valid(c, f)) {
        const double v = std::nearbyint((cs.value(c, f) - p) / step);
        if (std::fabs(v) > 2.0e9) {
          out.error = "residual exceeds int32";
          return out;
        }
        k = static_cast<std::int32_t>(v);
        rec = p + step * k;
      }
      q[c * nf + f] = k;
      r2 = r1;
      r1 = rec;
    }
  }
  std::vector<char> z(ZSTD_compressBound(q.size() * 4));
  const std::size_t zn = ZSTD_compress(z.data(), z.size(), q.data(), q.size() * 4, 19);
  enc_s = seconds_since(t0);
  if (ZSTD_isError(zn)) {
    out.error = ZSTD_getErrorName(zn);
    return out;
  }
  out.bytes = zn;
  std::vector<std::int32_t> back(q.size());
  out.decoded.assign(q.size(), 0.0);
  t0 = Clock::now();
  const std::size_t dn = ZSTD_decompress(back.data(), back.size() * 4, z.data(), zn);
  if (ZSTD_isError(dn) || dn != back.size() * 4) {
    out.error = "zstd decompress failed";
    return out;
  }
  for (std::size_t c = 0; c < cs.n_channels; ++c) {
    double r1 = 0, r2 = 0;
    for (std::size_t f = 0; f < nf; ++f) {
      const double p = f >= 2 ? 2 * r1 - r2 : (f == 1 ? r1 : 0.0);
      const double rec = p + step * back[c * nf + f];
      out.decoded[c * nf + f] = rec;
      r2 = r1;
      r1 = rec;
    }
  }
  dec_s = seconds_since(t0);
  return out;
}

// ZFP fixed-accuracy, tolerance = bound, on doubles. dims 1: each channel its own 1D array; dims 2: one
// 2D array (x = frames, y = channels).
Coded run_zfp(const ChannelSet& cs, double bound, int dims, double& enc_s, double& dec_s) {
  Coded out;
  std::vector<double> x = filled(cs);
  const std::size_t nf = cs.n_frames, nc = cs.n_channels;
  std::vector<std::vector<unsigned char>> streams;
  auto field_for = [&](double* p, std::size_t c) -> zfp_field* {
    if (dims == 1) return zfp_field_1d(p + c * nf, zfp_type_double, nf);
    return zfp_field_2d(p, zfp_type_double, nf, nc);
  };
  const std::size_t parts = dims == 1 ? nc : 1;
  auto t0 = Clock::now();
  for (std::size_t c = 0; c < parts; ++c) {
    zfp_field* field = field_for(x.data(), c);
    zfp_stream* zfp = zfp_stream_open(nullptr);
    zfp_stream_set_accuracy(zfp, bound);
    std::vector<unsigned char> buf(zfp_stream_maximum_size(zfp, field));
    bitstream* bs = stream_open(buf.data(), buf.size());
    zfp_stream_set_bit_stream(zfp, bs);
    zfp_stream_rewind(zfp);
    const std::size_t n = zfp_compress(zfp, field);
    buf.resize(n);
    out.bytes += n;
    streams.push_back(std::move(buf));
    zfp_field_free(field);
    zfp_stream_close(zfp);
    stream_close(bs);
    if (n == 0) {
      out.error = "zfp_compress failed";
      return out;
    }
  }
  enc_s = seconds_since(t0);
  out.decoded.assign(x.size(), 0.0);
  t0 = Clock::now();
  for (std::size_t c = 0; c < parts; ++c) {
    zfp_field* field = field_for(out.decoded.data(), c);
    zfp_stream* zfp = zfp_stream_open(nullptr);
    zfp_stream_set_accuracy(zfp, bound);
    bitstream* bs = stream_open(streams[c].data(), streams[c].size());
    zfp_stream_set_bit_stream(zfp, bs);
    zfp_stream_rewind(zfp);
    const std::size_t n = zfp_decompress(zfp, field);
    zfp_field_free(field);
    zfp_stream_close(zfp);
    stream_close(bs);
    if (n == 0) {
      out.error = "zfp_decompress failed";
      return out;
    }
  }
  dec_s = seconds_since(t0);
  return out;
}

// zstd -19 on the coordinates as float32 (the C3D source precision), channel-major.
Coded run_zstd_float32(const ChannelSet& cs, double, double& enc_s, double& dec_s) {
  Coded out;
  std::vector<float> f(cs.x.size());
  auto t0 = Clock::now();
  for (std::size_t i = 0; i < f.size(); ++i) f[i] = cs.valid[i] ? static_cast<float>(cs.x[i]) : 0.0f;
  std::vector<char> z(ZSTD_compressBound(f.size() * 4));
  const std::size_t zn = ZSTD_compress(z.data(), z.size(), f.data(), f.size() * 4, 19);
  enc_s = seconds_since(t0);
  if (ZSTD_isError(zn)) {
    out.error = ZSTD_getErrorName(zn);
    return out;
  }
  out.bytes = zn;
  std::vector<float> back(f.size());
  out.decoded.assign(f.size(), 0.0);
  t0 = Clock::now();
  const std::size_t dn = ZSTD_decompress(back.data(), back.size() * 4, z.data(), zn);
  if (ZSTD_isError(dn)) {
    out.error = "zstd decompress failed";
    return out;
  }
  std::copy(back.begin(), back.end(), out.decoded.begin());
  dec_s = seconds_since(t0);
  return out;
}

struct Totals {
  std::size_t bytes = 0, coords = 0;
  double max_err = 0, enc_s = 0, dec_s = 0;
  bool ok = true;
};

void usage() {
  std::printf(
      "usage: mocarc_bench [--data DIR] [--bounds 0.1,0.5,1.0] [--repeat N] [--only SUBSTRING] [--methods a,b]\n"
      "                    [--threads N] [--all]\n"
      "Prints Markdown tables of codec bytes, error and speed on the dance recordings in DIR\n"
      "(default: ../shared/data beside the source tree); --all: on every recording in DIR (.c3d, .trc, .csv).\n"
      "--threads N runs mocarc's schemes on N threads (default 1: the figures are per core).\n");
}

}  // namespace

int main(int argc, char** argv) {
  // Freed buffers are kept for reuse (as the mocarc CLI does): every method's output is allocated per run,
  // and on this project's VM a fresh page costs ~12 us to fault in, which at 5 MB per decode of a ChoreoNet
  // take capped every method below ~170 MB/s. The figures are then steady-state codec speed per core.
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  // And the heap is grown and faulted in once, before any timing: without it, whether a decode's output landed
  // on reused pages or on fresh ones depended on how the encode before it had split the free memory, so the same
  // decode ran at 2.4x different speeds in two builds (and in two block layouts of one file) that execute the
  // same instructions (callgrind). With it, every timed run works in memory that has been touched before.
  {
    constexpr std::size_t kHeapReserve = std::size_t{256} << 20;  // > the peak heap of a whole run (97 MB RSS)
    char* p = static_cast<char*>(std::malloc(kHeapReserve));
    if (p) {
      for (std::size_t i = 0; i < kHeapReserve; i += 4096) p[i] = 1;
      asm volatile("" : : "r"(p) : "memory");  // the writes stay
      std::free(p);
    }
  }
  std::string data = MOCARC_SHARED_DATA_DIR;
  std::vector<double> bounds = {0.1, 0.5, 1.0};
  int repeat = 3;
  std::string only, only_methods;
  bool all_files = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--data" && i + 1 < argc) data = argv[++i];
    else if (a == "--repeat" && i + 1 < argc) repeat = std::max(1, std::atoi(argv[++i]));
    else if (a == "--only" && i + 1 < argc) only = argv[++i];
    else if (a == "--threads" && i + 1 < argc) g_threads = static_cast<unsigned>(std::max(1, std::atoi(argv[++i])));
    else if (a == "--methods" && i + 1 < argc) only_methods = "," + std::string(argv[++i]) + ",";
    else if (a == "--all") all_files = true;
    else if (a == "--bounds" && i + 1 < argc) {
      bounds.clear();
      std::string s = argv[++i];
      for (std::size_t p = 0; p <= s.size();) {
        const std::size_t q = std::min(s.find(',', p), s.size());
        bounds.push_back(std::atof(s.substr(p, q - p).c_str()));
        p = q + 1;
      }
    } else {
      usage();
      return a == "--help" ? 0 : 2;
    }
  }

  std::vector<std::pair<std::string, Method>> methods;
  for (std::string_view name : {kDefaultScheme, kStudyScheme}) {
    const Scheme* s = find_scheme(name);
    if (!s) {
      std::printf("> note: scheme `%s` is not compiled in: skipped\n\n", std::string(name).c_str());
      continue;
    }
    methods.emplace_back(std::string(name), [s](const ChannelSet& cs, double b, double& e, double& d) {
      return run_scheme(*s, cs, b, e, d);
    });
  }
  methods.emplace_back("2nd-order+zstd19", run_second_order);
  methods.emplace_back("zfp-acc-1d", [](const ChannelSet& cs, double b, double& e, double& d) { return run_zfp(cs, b, 1, e, d); });
  methods.emplace_back("zfp-acc-2d", [](const ChannelSet& cs, double b, double& e, double& d) { return run_zfp(cs, b, 2, e, d); });
  methods.emplace_back("zstd19-float32", run_zstd_float32);
  if (!only_methods.empty())
    std::erase_if(methods, [&](const auto& m) { return only_methods.find("," + m.first + ",") == std::string::npos; });

  std::map<std::pair<std::string, double>, Totals> totals;
  std::printf("Codec bytes only (the HDF5 container adds a fixed few KB per file, see `mocarc inspect`).\n"
              "bits/coord = codec bytes * 8 / valid coordinates; ratio = 4 bytes per valid coordinate / codec bytes;\n"
              "MB/s = 4 bytes per valid coordinate / seconds, one thread, best of %d; max err in mm, measured.\n\n",
              repeat);
  // --all: every recording of DIR (.c3d, .trc, .csv, in name order) instead of the dance files.
  std::vector<std::string> files(std::begin(kDanceFiles), std::end(kDanceFiles));
  if (all_files) {
    files.clear();
    std::error_code ec;
    for (const auto& e : std::filesystem::recursive_directory_iterator(data, ec)) {
      const std::string ext = e.path().extension().string();
      if (e.is_regular_file() && (ext == ".c3d" || ext == ".trc" || ext == ".csv"))
        files.push_back(std::filesystem::relative(e.path(), data).generic_string());
    }
    std::sort(files.begin(), files.end());
  }
  for (const std::string& file : files) {
    const char* rel = file.c_str();
    if (!only.empty() && std::string(rel).find(only) == std::string::npos) continue;
    const std::string path = (std::filesystem::path(data) / rel).string();
    auto rec = read_recording(path);
    if (!rec) {
      std::printf("> %s: skipped: %s\n\n", rel, rec.error().message.c_str());
      continue;
    }
    const double mm_per_unit = millimetres_per_unit(rec->units);
    if (mm_per_unit <= 0) {
      std::printf("> %s: skipped: unknown units '%s'\n\n", rel, rec->units.c_str());
      continue;
    }
    const ChannelSet cs = channels_from_recording(*rec);
    std::size_t valid = 0;
    for (auto v : cs.valid) valid += v != 0;
    std::printf("### %s (%zu markers, %zu frames, %.2f Hz, %zu valid coordinates)\n\n", rel, rec->n_markers(),
                rec->n_frames, rec->rate_hz, valid);
    std::printf("| method | bound mm | bits/coord | ratio | max err mm | enc MB/s | dec MB/s |\n|---|---|---|---|---|---|---|\n");
    for (double bound_mm : bounds) {
      const double bound = bound_mm / mm_per_unit;
      for (const auto& [name, method] : methods) {
        if (name == "zstd19-float32" && bound_mm != bounds.front()) continue;  // lossless: once is enough
        double best_e = INFINITY, best_d = INFINITY;
        Coded c;
        for (int r = 0; r < repeat; ++r) {
          double e = 0, d = 0;
          c = method(cs, bound, e, d);
          if (!c.error.empty()) break;
          best_e = std::min(best_e, e);
          best_d = std::min(best_d, d);
        }
        Totals& t = totals[{name, name == "zstd19-float32" ? 0.0 : bound_mm}];
        if (!c.error.empty()) {
          std::printf("| %s | %.1f | failed: %s | | | | |\n", name.c_str(), bound_mm, c.error.c_str());
          t.ok = false;
          continue;
        }
        double worst = 0;
        for (std::size_t i = 0; i < cs.x.size(); ++i)
          if (cs.valid[i]) worst = std::max(worst, std::fabs(c.decoded[i] - cs.x[i]) * mm_per_unit);
        const double mb = static_cast<double>(valid) * 4 / 1e6;
        const bool over = name != "zstd19-float32" && worst > bound_mm;
        std::printf("| %s | %s | %.3f | %.1f | %.4f%s | %.1f | %.1f |\n", name.c_str(),
                    name == "zstd19-float32" ? "lossless" : std::to_string(bound_mm).substr(0, 3).c_str(),
                    static_cast<double>(c.bytes) * 8 / static_cast<double>(valid),
                    static_cast<double>(valid) * 4 / static_cast<double>(c.bytes), worst, over ? " OVER THE BOUND" : "",
                    mb / best_e, mb / best_d);
        t.bytes += c.bytes;
        t.coords += valid;
        t.max_err = std::max(t.max_err, worst);
        t.enc_s += best_e;
        t.dec_s += best_d;
      }
    }
    std::printf("\n");
  }
  std::printf("### Total over the recordings above\n\n| method | bound mm | bits/coord | ratio | max err mm | enc MB/s | dec MB/s |\n|---|---|---|---|---|---|---|\n");
  for (const auto& [key, t] : totals) {
    if (!t.coords) continue;
    const double mb = static_cast<double>(t.coords) * 4 / 1e6;
    std::printf("| %s | %s | %.3f | %.1f | %.4f | %.1f | %.1f |%s\n", key.first.c_str(),
                key.second == 0 ? "lossless" : std::to_string(key.second).substr(0, 3).c_str(),
                static_cast<double>(t.bytes) * 8 / static_cast<double>(t.coords),
                static_cast<double>(t.coords) * 4 / static_cast<double>(t.bytes), t.max_err, mb / t.enc_s, mb / t.dec_s,
                t.ok ? "" : " (some recordings failed)");
  }
  return 0;
}
