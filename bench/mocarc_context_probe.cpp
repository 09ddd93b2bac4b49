// mocarc_context_probe: an experiment, not a codec of mocarc. Measures what a context from the marker's previous axis
// would save the coefficient decisions of bitstream v4 (spec/CODEC-mocarc-dct.md §6.1): the real encoder's
// segments are parsed back, and the adaptive cost (v4's models, trained initial table, reset per segment, the
// update rule of §5.2) of the zero, gt1, gt2, rest prefix and rest_msb decisions is summed twice: with v4's
// contexts, and with every one of those models split by a bucket of |q| of the same marker's previous axis
// (x for y, y for z; x keeps v4's) at the same coefficient index, in the same block (its final coefficients,
// after its prediction). Direct bits and corrections are the same in both and are not counted.
//
// With --block, the bucket is of |q| of the same channel's previous block at the same index instead (the first
// block keeps v4's).
//
// With --rest-start, the contexts stay v4's and the binarisation of the rest prefix changes: instead of v4's unary
// code of the length L of |q| - 2 from 1 up, a first decision tells whether L exceeds a start length S(row) (per
// rest row, the rounded mean length of the row over the files), then a unary code away from S, up or down, each
// position with its own adaptive model. Its initial probabilities are counted on the same files first (an upper
// bound of what a trained table gives). Prints the decisions and bits of the rest prefix both ways.
//
// With --pred-cutoff, each predicted segment is costed again (coefficient decisions plus their direct bits) with the
// prediction of §3.1 applied only below a cutoff kp and a weight w_high (0 or 8) above it, for a grid of kp; its
// final coefficients are the same, so the reconstruction and corrections are too. The best choice per segment is
// charged 3 bits of signalling. Prints the bits both ways and how often each choice wins.
//
// With --rate, the coefficient decisions are costed with 15-bit probabilities and an adaptation shift that grows with
// the uses of a model (schedules s0 until n1 uses, s1 until n2, then s2), against v4's fixed shift 4.
//
// Usage: mocarc_context_probe [--block | --rest-start | --pred-cutoff | --rate] FILE...
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string_view>
#include <vector>

#include "codec/mocarc_dct_format.hpp"
#include "codec/mocarc_dct_rc.hpp"
#include "mocarc/codec.hpp"
#include "mocarc/recording_io.hpp"

namespace {

using namespace mocarc;
using namespace mocarc::detail::dct;

bool g_mode_block = false;        // --block: the context comes from the same channel's previous block instead
bool g_mode_rest = false;         // --rest-start: v4's rest prefix against one that starts at a length per row
bool g_mode_pcut = false;         // --pred-cutoff: a predicted segment's prediction stops at a band edge
constexpr unsigned kBuckets = 5;  // |q_prev_axis[k]| = 0, 1, 2-3, >= 4; 4: no previous axis (x)

unsigned bucket(std::int64_t v) {
  const std::uint64_t a = static_cast<std::uint64_t>(v < 0 ? -v : v);
  return a == 0 ? 0u : a == 1 ? 1u : a < 4 ? 2u : 3u;
}

struct Cost {
  double bits = 0;
  double raw = 0;  // direct bits: signs and the rest suffix below its first bit
  std::uint64_t decisions = 0;
  void bit(std::uint16_t& p, unsigned b) {
    const double p0 = p / 2048.0;
    bits -= std::log2(b ? 1.0 - p0 : p0);
    ++decisions;
    p = adapt(p, b != 0);
  }
};

// --rest-start: the rest prefix as a start length per row and a unary code away from it.
constexpr unsigned kMaxLen = 64;
struct RestStart {
  std::array<double, kRestRows> len_sum{}, count{};     // pass 0: the mean length per row
  std::array<unsigned, kRestRows> start{};
  // models: [row][0] above S?; [row][1 + i] up: L > S + 1 + i?; [row][kMaxLen + i] down: L < S - i?
  std::vector<std::array<std::uint64_t, 2>> counts = std::vector<std::array<std::uint64_t, 2>>(kRestRows * 2 * kMaxLen);
  std::vector<std::uint16_t> init = std::vector<std::uint16_t>(kRestRows * 2 * kMaxLen, kProbInit);
  int pass = 0;  // 0: lengths, 1: decision counts for the initial table, 2: costs
  Cost cost, v4;
  std::vector<std::uint16_t> m;  // this segment's models
  void reset() { m = init; }
  void decide(std::size_t i, unsigned b) {
    if (pass == 1) ++counts[i][b];
    if (pass == 2) cost.bit(m[i], b);
  }
  void code(unsigned row, unsigned L) {
    if (pass == 0) {
      len_sum[row] += L;
      count[row] += 1;
      return;
    }
    const unsigned S = start[row];
    const std::size_t base = std::size_t{row} * 2 * kMaxLen;
    decide(base, L > S);
    if (L > S) {
      for (unsigned i = S + 1;; ++i) {  // L > i?
        decide(base + 1 + (i - S - 1), L > i);
        if (L <= i) break;
      }
    } else {
      for (unsigned i = S; i > 1; --i) {  // L < i?
        decide(base + kMaxLen + (S - i), L < i);
        if (L >= i) break;
      }
    }
  }
  void finish_pass() {
    if (pass == 0)
      for (unsigned r = 0; r < kRestRows; ++r) start[r] = count[r] > 0 ? std::max(1u, static_cast<unsigned>(std::lround(len_sum[r] / count[r]))) : 1u;
    if (pass == 1)
      for (std::size_t i = 0; i < counts.size(); ++i) {
        const auto [n0, n1] = counts[i];
        init[i] = n0 + n1 == 0 ? kProbInit
                               : static_cast<std::uint16_t>(std::clamp(std::lround(2048.0 * static_cast<double>(n0 + 1) / static_cast<double>(n0 + n1 + 2)), 31L, 2017L));
      }
    ++pass;
  }
};
RestStart g_rest;

// --pred-cutoff: (kp, w_high): the weight of §3.1 for k < kp, w_high above
constexpr std::array<std::pair<std::size_t, unsigned>, 14> kCuts{{{16, 0}, {32, 0}, {64, 0}, {128, 0}, {256, 0}, {512, 0}, {1024, 0},
                                                                  {16, 8}, {32, 8}, {64, 8}, {128, 8}, {256, 8}, {512, 8}, {1024, 8}}};

// --rate: the same decisions with 15-bit probabilities and an adaptation shift that grows with a model's uses.
struct RateSchedule {
  unsigned s0, n1, s1, n2, s2;
};
RateSchedule g_sched{4, 1u << 30, 4, 1u << 30, 4};
constexpr std::array<RateSchedule, 10> kScheds{{{4, 1u << 30, 4, 1u << 30, 4},
                                                {4, 16, 5, 1u << 30, 5},
                                                {4, 32, 5, 1u << 30, 5},
                                                {4, 16, 5, 48, 6},
                                                {4, 32, 5, 96, 6},
                                                {3, 4, 4, 32, 5},
                                                {3, 8, 4, 48, 5},
                                                {4, 24, 5, 80, 6},
                                                {5, 1u << 30, 5, 1u << 30, 5},
                                                {3, 2, 4, 24, 5}}};
bool g_mode_rate = false;
struct CostVar {
  double bits = 0, raw = 0;
  std::uint64_t decisions = 0;
  const std::uint16_t* base = nullptr;
  std::vector<std::uint32_t> p15 = std::vector<std::uint32_t>(sizeof(Models) / 2);
  std::vector<std::uint32_t> n = std::vector<std::uint32_t>(sizeof(Models) / 2);
  void reset(const Models& m) {
    base = reinterpret_cast<const std::uint16_t*>(&m);
    for (std::size_t i = 0; i < p15.size(); ++i) p15[i] = std::uint32_t{base[i]} << 4, n[i] = 0;
  }
  void bit(std::uint16_t& p, unsigned b) {
    const std::size_t i = static_cast<std::size_t>(&p - base);
    const double p0 = p15[i] / 32768.0;
    bits -= std::log2(b ? 1.0 - p0 : p0);
    ++decisions;
    const unsigned sh = n[i] < g_sched.n1 ? g_sched.s0 : n[i] < g_sched.n2 ? g_sched.s1 : g_sched.s2;
    std::int32_t q = static_cast<std::int32_t>(p15[i]);
    q += ((b ? 0 : 32768) - q) >> sh;
    p15[i] = static_cast<std::uint32_t>(std::clamp(q, 16, 32752));
    ++n[i];
  }
};

// The coefficient decisions of one segment (spec §6), models m (per bucket: ms[bucket(other[k])]).
template <class Pick, class C = Cost>
void cost_coefficients(const std::vector<std::int64_t>& c, Pick&& models_for, C& cost) {
  std::uint64_t p1 = 0, p2 = 0, p3 = 0, p4 = 0;
  for (std::size_t k = 1; k < c.size(); ++k) {
    Models& m = models_for(k);
    const std::uint64_t sum = p1 + (p2 + p3 + p4 + 1) / 2;
    const unsigned band = coefficient_band(k), cls = magnitude_class(sum);
    const std::uint64_t a = static_cast<std::uint64_t>(c[k] < 0 ? -c[k] : c[k]);
    cost.bit(m.zero[band * kClasses + cls], a != 0);
    if (a != 0) {
      cost.raw += 1;
      const unsigned g = std::min(band / 4, 3u) * kClasses + cls;
      cost.bit(m.gt1[g], a > 1);
      if (a > 1) {
        cost.bit(m.gt2[g], a > 2);
        if (a > 2) {
          const std::uint64_t v = a - 2;
          const unsigned len = static_cast<unsigned>(std::bit_width(v)), row = rest_row(sum);
          if (g_mode_rest) g_rest.code(row, len);
          const double bits0 = cost.bits;
          const std::uint64_t decisions0 = cost.decisions;
          for (unsigned i = 0; i + 1 < len; ++i) cost.bit(m.rest[row][i], 1);
          if (len < kGammaLen) cost.bit(m.rest[row][len - 1], 0);
          if (g_mode_rest && g_rest.pass == 2) {  // v4's rest prefix, for the comparison
            g_rest.v4.bits += cost.bits - bits0;
            g_rest.v4.decisions += cost.decisions - decisions0;
          }
          if (len >= 2) cost.raw += len - 2;
          if (len >= 2) cost.bit(m.rest_msb[row][std::min(len, kMsbLengths - 1)], static_cast<unsigned>((v >> (len - 2)) & 1));
        }
      }
    }
    p4 = p3;
    p3 = p2;
    p2 = p1;
    p1 = std::min<std::uint64_t>(a, 1u << 20);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: mocarc_context_probe [--block | --rest-start | --pred-cutoff | --rate] FILE...\n");
    return 2;
  }
  const Scheme* dct = find_scheme("mocarc-dct");
  if (!dct) return 1;
  int first = 1;
  if (std::string_view(argv[1]) == "--block") {
    g_mode_block = true;
    first = 2;
  } else if (std::string_view(argv[1]) == "--rate") {
    g_mode_rate = true;
    first = 2;
  } else if (std::string_view(argv[1]) == "--pred-cutoff") {
    g_mode_pcut = true;
    first = 2;
  } else if (std::string_view(argv[1]) == "--rest-start") {
    g_mode_rest = true;
    first = 2;
  }
  if (g_mode_rest)
    std::printf("| bound mm | v4 rest prefix decisions | bits | from the start length: decisions | bits | change of the bits |\n"
                "|---|---|---|---|---|---|\n");
  else if (!g_mode_pcut && !g_mode_rate)
    std::printf("| bound mm | v4 coefficient decisions, bits | with the bucket of the %s, bits | change |\n|---|---|---|---|\n",
                g_mode_block ? "previous block" : "previous axis");
  for (double bound_mm : {0.5, 1.0}) {
    Cost base, split;
    double base_raw = 0, pc_v4 = 0, pc_best = 0, pc_direct = 0;
    std::vector<CostVar> rate_cost(kScheds.size());
    std::array<std::uint64_t, kCuts.size() + 1> pc_choice{};
    g_rest = RestStart{};
    for (int pass = 0; pass < (g_mode_rest ? 3 : 1); ++pass) {
    for (int f = first; f < argc; ++f) {
      auto rec = read_recording(argv[f]);
      if (!rec) {
        std::fprintf(stderr, "%s\n", rec.error().message.c_str());
        return 1;
      }
      const ChannelSet cs = channels_from_recording(*rec);
      EncodeOptions o;
      o.target = {TargetKind::max_abs_error, bound_mm / millimetres_per_unit(rec->units)};
      auto enc = dct->encode(cs, o);
      if (!enc) return 1;
      const EncodedLayout& L = enc->layout;
      std::vector<std::vector<std::int64_t>> prev_q(L.n_channels);  // the previous block's final coefficients
      for (std::size_t b = 0; b < L.n_blocks; ++b) {
        const std::size_t n = std::min(L.block_frames, L.n_frames - b * L.block_frames);
        // Every segment's symbols and final coefficients q (references resolved, spec §3.1).
        std::vector<SegmentSymbols> sym;
        std::vector<char> gap;
        std::vector<std::vector<std::int64_t>> q;
        if (!read_block_segments([&](std::size_t c) { return std::span<const std::uint8_t>(enc->segments[c * L.n_blocks + b]); },
                                 L.n_channels, n, kFormatVersion, sym, q, gap))
          return 1;
        for (std::size_t c = 0; c < L.n_channels; ++c) {
          if (gap[c]) continue;
          Models mb;
          mb.reset();
          std::array<Models, kBuckets> ms;
          for (auto& m : ms) m.reset();
          const std::vector<std::int64_t>* other = nullptr;
          if (g_mode_block) {
            if (b > 0 && !prev_q[c].empty()) other = &prev_q[c];
          } else if (c % 3 != 0 && !gap[c - 1]) {
            other = &q[c - 1];
          }
          g_rest.reset();
          // --rest-start runs three passes over the files; v4's cost counts in the last one only.
          Cost scratch;
          Cost& v4_cost = g_mode_rest && pass < 2 ? scratch : base;
          const double bits_before = v4_cost.bits, raw_before = base_raw;
          cost_coefficients(sym[c].coefficients, [&](std::size_t) -> Models& { return mb; }, v4_cost);
          if (g_mode_rest) continue;
          if (g_mode_rate) {
            for (std::size_t si = 0; si < kScheds.size(); ++si) {
              g_sched = kScheds[si];
              Models m;
              m.reset();
              rate_cost[si].reset(m);
              cost_coefficients(sym[c].coefficients, [&](std::size_t) -> Models& { return m; }, rate_cost[si]);
            }
            continue;
          }
          if (g_mode_pcut) {
            base_raw += base.raw;
            base.raw = 0;
            if (sym[c].reference == kNoReference) {
              pc_direct += v4_cost.bits - bits_before + base_raw - raw_before;
              continue;
            }
            const double v4_seg = base.bits - bits_before + base_raw - raw_before;
            pc_v4 += v4_seg;
            const auto& qr = q[sym[c].reference];
            const auto& qc = q[c];
            double best = v4_seg;
            std::size_t best_i = 0;
            for (std::size_t i = 0; i < kCuts.size(); ++i) {
              const auto [kp, wh] = kCuts[i];
              std::vector<std::int64_t> d(std::max(qc.size(), qr.size()), 0);
              for (std::size_t k = 0; k < d.size(); ++k) {
                const std::int64_t qk = k < qc.size() ? qc[k] : 0, rk = k < qr.size() ? qr[k] : 0;
                const unsigned w = k < kp ? sym[c].weight : wh;
                d[k] = qk - static_cast<std::int64_t>(predict_coefficient(rk, w));
              }
              while (!d.empty() && d.back() == 0) d.pop_back();
              Models m;
              m.reset();
              Cost alt;
              cost_coefficients(d, [&](std::size_t) -> Models& { return m; }, alt);
              const double total = alt.bits + alt.raw + 2.0 * std::log2(double(d.size() + 1)) - 2.0 * std::log2(double(sym[c].coefficients.size() + 1));
              if (total < best) { best = total; best_i = i + 1; }
            }
            ++pc_choice[best_i];
            pc_best += best + 3.0;  // a choice of the grid signalled in about 3 bits
            continue;
          }
          cost_coefficients(sym[c].coefficients, [&](std::size_t k) -> Models& {
            if (!other) return ms[kBuckets - 1];
            return ms[bucket(k < other->size() ? (*other)[k] : 0)];
          }, split);
        }
        prev_q = q;
      }
    }
    if (g_mode_rest) g_rest.finish_pass();
    }
    if (g_mode_rate) {
      for (std::size_t si = 0; si < kScheds.size(); ++si)
        std::printf("%.1f mm: shift %u, from %u uses %u, from %u uses %u: %.0f bits (v4 %.0f): %+.2f %%\n", bound_mm, kScheds[si].s0, kScheds[si].n1,
                    kScheds[si].s1, kScheds[si].n2, kScheds[si].s2, rate_cost[si].bits, base.bits, 100.0 * (rate_cost[si].bits / base.bits - 1));
      continue;
    }
    if (g_mode_pcut) {
      std::printf("%.1f mm: direct segments %.0f bits; predicted segments v4 %.0f bits, best cutoff %.0f bits (%+.2f %%); all coefficient bits %+.2f %%\n", bound_mm,
                  pc_direct, pc_v4, pc_best, 100.0 * (pc_best / pc_v4 - 1), 100.0 * (pc_best - pc_v4) / (pc_v4 + pc_direct));
      std::printf("choices: v4 %llu", static_cast<unsigned long long>(pc_choice[0]));
      for (std::size_t i = 0; i < kCuts.size(); ++i) std::printf(", k<%zu w=%u: %llu", kCuts[i].first, kCuts[i].second, static_cast<unsigned long long>(pc_choice[i + 1]));
      std::printf("\n");
      continue;
    }
    if (g_mode_rest) {
      const Cost &v4 = g_rest.v4, &alt = g_rest.cost;
      std::printf("| %.1f | %llu | %.0f | %llu | %.0f | %+.2f %% of the coefficient bits |\n", bound_mm,
                  static_cast<unsigned long long>(v4.decisions), v4.bits, static_cast<unsigned long long>(alt.decisions), alt.bits,
                  100.0 * (alt.bits - v4.bits) / base.bits);
      continue;
    }
    std::printf("| %.1f | %.0f | %.0f | %+.2f %% |\n", bound_mm, base.bits, split.bits, 100.0 * (split.bits / base.bits - 1.0));
  }
  return 0;
}
