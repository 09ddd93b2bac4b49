// mocarc_refs_probe: an experiment, not a codec of mocarc. Measures what a second reference per segment would save
// (spec/CODEC-mocarc-dct.md §3.1 allows one): the real encoder's segments are parsed back and their final
// coefficients q computed (after their prediction); each segment j is then re-expressed against two references,
// d = q_j - ((wa q_a + wb q_b + 8) >> 4), with the same final q, hence the same reconstruction and corrections, and
// costed exactly: write_segment's bytes of d with j's own corrections and a one-byte header, plus 2 bytes (3-4 for
// channels >= 128) for the second channel and the two weights. a is j's reference, or the best single one by the
// ranking's estimate for a segment coded directly; b and (wa, wb) in {4, 8, 12, 16, 20} x {-8, -4, 4, 8, 12} are
// the six best by that estimate, and the smallest of those six and j's own segment is kept.
// The references must stay a graph without cycles and chains of at most kMaxReferenceDepth links:
//   default   the encoder's graph, each segment (in channel order) adding a second edge that closes no cycle and
//             keeps every chain within the limit;
//   --order   the channels in order of the encoder's chains (no reference first), each choosing both references
//             among the channels before it.
// Prints per bound: codec bytes as written and with two references, and how many segments take two.
//
// Usage: mocarc_refs_probe [--order] [--bounds 0.1,0.5,1.0] FILE...
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

#include "codec/mocarc_dct_format.hpp"
#include "mocarc/codec.hpp"
#include "mocarc/recording_io.hpp"

namespace {

using namespace mocarc;
using namespace mocarc::detail::dct;

// The ranking's rough bits of a coefficient (mocarc_dct.cpp's cost model): 0.5, 4.5, else 6 + 2 log2 |v|.
double rough_bits(std::int64_t v) {
  const double a = std::fabs(static_cast<double>(v));
  return a == 0 ? 0.5 : a == 1 ? 4.5 : 6 + 2 * std::log2(a);
}

std::int64_t at(const std::vector<std::int64_t>& q, std::size_t k) { return k < q.size() ? q[k] : 0; }

struct Totals {
  double written = 0, two = 0;
  std::size_t segments = 0, with_two = 0;
};

bool probe_block(const EncodedSet& enc, std::size_t b, bool order_mode, Totals& t) {
  const EncodedLayout& L = enc.layout;
  const std::size_t C = L.n_channels, n = std::min(L.block_frames, L.n_frames - b * L.block_frames);
  std::vector<SegmentSymbols> sy(C);
  std::vector<std::vector<std::int64_t>> q(C);
  std::vector<char> gap(C, 0), done(C, 0);
  for (std::size_t c = 0; c < C; ++c) {
    bool all_gap = false;
    if (!read_segment(enc.segments[c * L.n_blocks + b], n, sy[c], all_gap)) return false;
    gap[c] = all_gap ? 1 : 0;
    done[c] = gap[c];
  }
  for (bool progress = true; progress;) {  // the final q, references first
    progress = false;
    for (std::size_t c = 0; c < C; ++c) {
      if (done[c] || (sy[c].reference != kNoReference && !done[sy[c].reference])) continue;
      const std::span<const std::int64_t> ref =
          sy[c].reference == kNoReference ? std::span<const std::int64_t>() : std::span<const std::int64_t>(q[sy[c].reference]);
      if (!segment_coefficients(sy[c], ref, q[c])) return false;
      done[c] = 1;
      progress = true;
    }
  }
  // The reference graph (one or two parents per channel) and its checks.
  std::vector<std::vector<std::size_t>> parents(C);
  for (std::size_t c = 0; c < C; ++c)
    if (!gap[c] && sy[c].reference != kNoReference) parents[c] = {sy[c].reference};
  std::function<bool(std::size_t, std::size_t)> reaches = [&](std::size_t x, std::size_t target) {
    if (x == target) return true;
    for (std::size_t y : parents[x])
      if (reaches(y, target)) return true;
    return false;
  };
  std::function<std::size_t(std::size_t)> depth = [&](std::size_t x) {
    std::size_t d = 0;
    for (std::size_t y : parents[x]) d = std::max(d, 1 + depth(y));
    return d;
  };
  auto deepest = [&] {
    std::size_t d = 0;
    for (std::size_t c = 0; c < C; ++c) d = std::max(d, depth(c));
    return d;
  };
  std::vector<std::size_t> order;
  for (std::size_t c = 0; c < C; ++c)
    if (!gap[c]) order.push_back(c);
  std::vector<std::size_t> rank(C, C);
  if (order_mode) std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return depth(x) < depth(y); });
  for (std::size_t i = 0; i < order.size(); ++i) rank[order[i]] = i;
  auto allowed = [&](std::size_t r, std::size_t j) {  // may r be a reference of j
    if (r == j || gap[r] || q[r].empty()) return false;
    return order_mode ? rank[r] < rank[j] : !reaches(r, j);
  };
  const int kWeightsA[] = {4, 8, 12, 16, 20}, kWeightsB[] = {-8, -4, 4, 8, 12};
  for (std::size_t j : order) {
    const double own = static_cast<double>(enc.segments[j * L.n_blocks + b].size());
    ++t.segments;
    t.written += own;
    double best = own;
    const std::vector<std::int64_t>& qj = q[j];
    std::size_t a = sy[j].reference;
    if (a == kNoReference || (order_mode && rank[a] > rank[j])) {  // the best single reference by the estimate
      a = kNoReference;
      double best1 = 0;
      for (const std::int64_t v : qj) best1 += rough_bits(v);
      for (std::size_t r = j % 3; r < C; r += 3) {
        if (!allowed(r, j)) continue;
        for (const int w : {16, 8, 12, 14, 18}) {
          double c = 0;
          for (std::size_t k = 0; k < std::max(qj.size(), q[r].size()); ++k) c += rough_bits(at(qj, k) - ((at(q[r], k) * w + 8) >> 4));
          if (c < best1) {
            best1 = c;
            a = r;
          }
        }
      }
    }
    std::size_t chosen = kNoReference;
    if (a != kNoReference && !qj.empty()) {
      struct Candidate {
        double estimate;
        std::size_t r;
        int wa, wb;
      };
      std::vector<Candidate> candidates;
      for (std::size_t r = j % 3; r < C; r += 3) {
        if (r == a || !allowed(r, j)) continue;
        const std::size_t m = std::max({qj.size(), q[a].size(), q[r].size()});
        for (const int wa : kWeightsA)
          for (const int wb : kWeightsB) {
            double c = 0;
            for (std::size_t k = 0; k < m; ++k) c += rough_bits(at(qj, k) - ((at(q[a], k) * wa + at(q[r], k) * wb + 8) >> 4));
            candidates.push_back({c, r, wa, wb});
          }
      }
      std::sort(candidates.begin(), candidates.end(), [](const Candidate& x, const Candidate& y) { return x.estimate < y.estimate; });
      for (std::size_t i = 0; i < std::min<std::size_t>(candidates.size(), 6); ++i) {
        const Candidate& cd = candidates[i];
        const std::size_t m = std::max({qj.size(), q[a].size(), q[cd.r].size()});
        SegmentSymbols s = sy[j];
        s.reference = kNoReference;
        s.weight = kWeightOne;
        s.coefficients.assign(m, 0);
        std::size_t last = 0;
        for (std::size_t k = 0; k < m; ++k) {
          s.coefficients[k] = at(qj, k) - ((at(q[a], k) * cd.wa + at(q[cd.r], k) * cd.wb + 8) >> 4);
          if (s.coefficients[k] != 0) last = k + 1;
        }
        s.coefficients.resize(last);
        std::vector<std::uint8_t> out;
        write_segment(s, n, out);
        const double size = static_cast<double>(out.size()) + 2 + (a >= 128 ? 1 : 0) + (cd.r >= 128 ? 1 : 0);
        if (size >= best) continue;
        const std::vector<std::size_t> kept = parents[j];
        parents[j] = {a, cd.r};
        const bool fits = deepest() <= kMaxReferenceDepth;
        parents[j] = kept;
        if (!fits) continue;
        best = size;
        chosen = cd.r;
      }
    }
    if (chosen != kNoReference) {
      parents[j] = {a, chosen};
      ++t.with_two;
    }
    t.two += best;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  bool order_mode = false;
  std::vector<double> bounds = {0.1, 0.5, 1.0};
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--order") {
      order_mode = true;
    } else if (arg == "--bounds" && i + 1 < argc) {
      bounds.clear();
      const std::string list = argv[++i];
      for (std::size_t p = 0; p <= list.size();) {
        const std::size_t e = std::min(list.find(',', p), list.size());
        bounds.push_back(std::atof(list.substr(p, e - p).c_str()));
        p = e + 1;
      }
    } else {
      files.push_back(arg);
    }
  }
  if (files.empty()) {
    std::fprintf(stderr, "usage: mocarc_refs_probe [--order] [--bounds 0.1,0.5,1.0] FILE...\n");
    return 2;
  }
  const Scheme* dct = find_scheme("mocarc-dct");
  if (!dct) return 1;
  std::printf("| bound mm | codec bytes | with two references | change | segments with two |\n|---|---|---|---|---|\n");
  for (const double bound_mm : bounds) {
    Totals t;
    for (const std::string& f : files) {
      auto rec = read_recording(f);
      if (!rec) {
        std::fprintf(stderr, "mocarc_refs_probe: %s\n", rec.error().message.c_str());
        return 1;
      }
      const ChannelSet cs = channels_from_recording(*rec);
      EncodeOptions o;
      o.target = {TargetKind::max_abs_error, bound_mm / millimetres_per_unit(rec->units)};
      o.threads = 1;
      auto enc = dct->encode(cs, o);
      if (!enc) {
        std::fprintf(stderr, "mocarc_refs_probe: %s: %s\n", f.c_str(), enc.error().message.c_str());
        return 1;
      }
      for (std::size_t b = 0; b < enc->layout.n_blocks; ++b)
        if (!probe_block(*enc, b, order_mode, t)) {
          std::fprintf(stderr, "mocarc_refs_probe: %s: a segment did not parse\n", f.c_str());
          return 1;
        }
    }
    std::printf("| %.1f | %.0f | %.0f | %+.2f %% | %zu of %zu |\n", bound_mm, t.written, t.two, 100 * (t.two / t.written - 1),
                t.with_two, t.segments);
  }
  return 0;
}
