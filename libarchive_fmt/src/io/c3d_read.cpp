// c3d_read.cpp: parse_c3d (FORMATS.md §1).
//
// What a C3D file becomes. Marker coordinates go to rec.xyz / rec.valid; everything else is kept VERBATIM as
// Recording::attachments, so that the archive stores it losslessly without knowing C3D and format_c3d can
// rebuild the original file byte for byte:
//
//   "c3d.header"          The 512-byte header block exactly as in the file (§1.3). Zero bytes before it (§1.1)
//                         are not included; their count is the property "c3d.leading_zero_bytes".
//   "c3d.pre_parameters"  Only when the header's parameter pointer is > 2: the bytes between the end of the
//                         header block and the first parameter block, verbatim.
//   "c3d.parameters"      The whole parameter section, from the first parameter block up to the data start
//                         block (the one used, see "c3d.data_start_block"), verbatim (§1.4, §1.7).
//   "c3d.point_word4"     The 4th word (residual + camera mask, §1.5) of every point sample, frame-major
//                         [frame][point], as the raw bytes of that word in the file: 2 bytes per sample for
//                         integer files, 4 for float files, in the file's processor format (§1.2).
//   "c3d.analog"          The analog part of every frame (§1.6), concatenated in frame order, raw bytes.
//   "c3d.trailing"        Only if present: the bytes after the last frame read (block padding, extra data).
//   "c3d.gap_xyz"         Only if present: the raw X,Y,Z bytes of the gap samples that are not the canonical
//                         "negative 4th word with X=Y=Z=0 bytes" (e.g. NaN, 9999999 or exact-zero gaps, or a
//                         negative word with garbage coordinates). Records of
//                         [uint32 little-endian sample index f*points+m][X,Y,Z raw bytes: 6 or 12], ascending.
//                         Not in the original design; it is what makes gap samples rebuild byte-identically.
//
// Properties (text): c3d.processor (intel|dec|mips), c3d.storage (integer|float), c3d.point_scale,
// c3d.residual_scale, c3d.point_rate, c3d.points, c3d.analog_used, c3d.analog_rate,
// c3d.analog_samples_per_frame, c3d.first_frame, c3d.last_frame, c3d.frame_count, c3d.frame_count_source,
// c3d.parameter_block, c3d.data_start_block, c3d.leading_zero_bytes, c3d.groups, c3d.manufacturer (if any),
// c3d.header_events, c3d.event_time_convention, c3d.zero_is_gap.
//
// Gaps (valid = 0, coordinates NaN), per the recommended reader rule of §1.5: a negative 4th word (integer:
// int16; float: (int32) lround(float)), a non-finite coordinate, X=Y=Z=9999999 (Motion Analysis Cortex; applied
// to every file since no real coordinate is 10 km), and an exact (0,0,0) when options.zero_is_gap.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>

#include "io/c3d_detail.hpp"
#include "mocarc/c3d.hpp"

namespace mocarc {

using namespace c3d_detail;

namespace {

std::string fmt_g(double v, int digits = 9) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

std::string lower_trim(std::string s) {
  std::string out;
  for (char c : s)
    if (!std::isspace(static_cast<unsigned char>(c)) && c != '\0')
      out.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  return out;
}

bool is_whole_number(double v) { return std::isfinite(v) && v >= 0 && v <= kMaxIntegerParam && v == std::floor(v); }

Attachment make_attachment(std::string name, std::string description, std::vector<std::uint8_t> bytes) {
  Attachment a;
  a.name = std::move(name);
  a.description = std::move(description);
  a.bytes = std::move(bytes);
  return a;
}

}  // namespace

Result<Recording> parse_c3d(std::span<const std::uint8_t> bytes, const std::string& name,
                            const ReadOptions& options) {
  auto fail = [&](const std::string& why) { return input_error(name + ": " + why); };
  const std::size_t size = bytes.size();

  // §1.1: leading zero bytes, then the header block.
  std::size_t zeros = 0;
  while (zeros < size && bytes[zeros] == 0) ++zeros;
  if (zeros == size) return fail("the file holds only zero bytes, not a C3D file");
  if (size - zeros < 512) return fail("the file is too short for a C3D header (" + std::to_string(size) + " bytes)");
  const std::uint8_t* hdr = bytes.data() + zeros;
  if (hdr[1] != 0x50) return fail("not a C3D file (byte 2 of the header is not 0x50)");
  const std::size_t param_block = hdr[0];
  if (param_block < 2) return fail("the header's parameter block pointer is " + std::to_string(param_block) +
                                   " (it must be 2 or more)");
  const std::size_t param_offset = zeros + (param_block - 1) * 512;
  if (param_offset + 4 > size) return fail("the parameter section (block " + std::to_string(param_block) +
                                           ") lies beyond the end of the file");

  // §1.2: the processor type first.
  const int proc_byte = bytes[param_offset + 3];
  if (proc_byte < 84 || proc_byte > 86)
    return fail("unknown processor type " + std::to_string(proc_byte) + " in the parameter section (expected 84 "
                "Intel, 85 DEC or 86 MIPS)");
  const Processor proc = static_cast<Processor>(proc_byte);
  const std::size_t param_blocks = bytes[param_offset + 2];

  Recording rec;
  auto warn = [&](std::string m) { rec.warnings.push_back(std::move(m)); };

  // §1.4: the parameter section (walked within its declared blocks and the file).
  // Some writers declare fewer parameter blocks than they fill up to the data start (c3dorg/Dance*.c3d), so the
  // walk may run up to the header's data start block when that lies further on.
  std::size_t param_limit = std::max<std::size_t>(param_blocks, 1) * 512;
  {
    const std::size_t ds = get_u16(hdr + 16, proc);  // header word 9, decoded below as data_start_h
    if (ds > param_block) param_limit = std::max(param_limit, (ds - param_block) * 512);
  }
  param_limit = std::min(param_limit, size - param_offset);
  std::vector<std::uint8_t> sec(bytes.begin() + static_cast<std::ptrdiff_t>(param_offset),
                                bytes.begin() + static_cast<std::ptrdiff_t>(param_offset + param_limit));
  Params params(sec, parse_param_section(sec, param_limit, proc));
  for (const auto& n : params.section().notes) warn("Parameter section: " + n + ".");
  if (params.section().params.empty()) return fail("the parameter section holds no parameters");

  // Header fields (§1.3).
  const std::size_t points_h = get_u16(hdr + 2, proc);
  const std::size_t analog_total_h = get_u16(hdr + 4, proc);
  const std::size_t first_h = get_u16(hdr + 6, proc);
  const std::size_t last_h = get_u16(hdr + 8, proc);
  const double scale_h = get_f32(hdr + 12, proc);
  const std::size_t data_start_h = get_u16(hdr + 16, proc);
  const std::size_t analog_spf_h = get_u16(hdr + 18, proc);
  const double rate_h = get_f32(hdr + 20, proc);

  // Points.
  std::size_t points = points_h;
  const auto used_raw = params.number("POINT", "USED", 0, true);
  if (auto u = as_count(used_raw)) {
    points = *u;
    if (points != points_h)
      warn("The header says " + std::to_string(points_h) + " points per frame but POINT:USED says " +
           std::to_string(points) + "; using POINT:USED.");
  } else if (used_raw) {
    warn("POINT:USED is " + fmt_g(*used_raw) + ", not a count; using the header's point count " +
         std::to_string(points_h) + ".");
  } else {
    warn("POINT:USED is missing; using the header's point count " + std::to_string(points_h) + ".");
  }
  if (points == 0) return fail("the file holds no 3D points (POINT:USED is 0)");

  // Scale and storage (§1.5: the sign of POINT:SCALE; parameters win).
  bool scale_from_params = false;
  const double scale = choose_scale(params, hdr, proc, &scale_from_params);
  if (!std::isfinite(scale) || scale == 0.0)
    return fail("POINT:SCALE is " + fmt_g(scale) + ", so the point storage (integer or float) is unknown");
  if (scale_from_params && static_cast<float>(scale) != static_cast<float>(scale_h))
    warn("The header's point scale " + fmt_g(scale_h) + " differs from POINT:SCALE " + fmt_g(scale) +
         "; using POINT:SCALE.");
  const bool is_float = scale < 0;
  const std::size_t point_bytes = is_float ? 16 : 8;
  const std::size_t word_bytes = is_float ? 4 : 2;

  // Rate.
  double rate = rate_h;
  if (auto r = params.number("POINT", "RATE"); r && std::isfinite(*r) && *r > 0) {
    rate = *r;
    if (std::fabs(rate - rate_h) > 1e-4 * rate)
      warn("The header's frame rate " + fmt_g(rate_h) + " Hz differs from POINT:RATE " + fmt_g(rate) +
           " Hz; using POINT:RATE.");
  } else if (!(std::isfinite(rate) && rate > 0)) {
    return fail("neither POINT:RATE nor the header gives a positive frame rate");
  } else {
    warn("POINT:RATE is missing or invalid; using the header's frame rate " + fmt_g(rate) + " Hz.");
  }

  // Data start (parameters win, if they point inside the file after the parameter block).
  auto data_offset_of = [&](std::size_t block) -> std::size_t { return zeros + (block - 1) * 512; };
  auto plausible_start = [&](std::size_t block) {
    return block > param_block && data_offset_of(block) <= size;
  };
  std::size_t data_block = data_start_h;
  if (auto d = params.number("POINT", "DATA_START", 0, true)) {
    const std::size_t pd = as_count(d).value_or(0);  // 0 (never a usable block) for a value that is not a count
    if (pd != data_start_h) {
      if (plausible_start(pd)) {
        warn("The header's data start block " + std::to_string(data_start_h) + " differs from POINT:DATA_START " +
             std::to_string(pd) + "; using POINT:DATA_START.");
        data_block = pd;
      } else {
        warn("POINT:DATA_START " + std::to_string(pd) + " is not a usable block; using the header's data start "
             "block " + std::to_string(data_start_h) + ".");
      }
    }
  }
  if (!plausible_start(data_block))
    return fail("the data start block " + std::to_string(data_block) +
                " does not lie after the parameter section and inside the file");
  const std::size_t data_offset = data_offset_of(data_block);
  if (data_block < param_block + param_blocks)
    warn("The data section (block " + std::to_string(data_block) + ") starts inside the " +
         std::to_string(param_blocks) + " parameter blocks the parameter header declares.");

  // Analog layout (§1.6): channels x samples per frame, in the point storage's word size.
  std::size_t analog_used = analog_spf_h ? analog_total_h / analog_spf_h : 0;
  double analog_rate = static_cast<double>(analog_spf_h) * rate;
  std::size_t analog_spf = analog_spf_h;
  std::size_t analog_total = analog_total_h;
  {
    const auto au = params.number("ANALOG", "USED", 0, true);
    const auto ar = params.number("ANALOG", "RATE");
    if (auto n = as_count(au)) analog_used = *n;
    if (ar && std::isfinite(*ar) && *ar >= 0) analog_rate = *ar;
    if (au && *au == 0) {
      analog_spf = analog_total_h == 0 ? analog_spf_h : 0;
      analog_total = 0;
    } else if (au && ar && std::isfinite(*ar) && *ar > 0) {
      const double ratio = *ar / rate;
      const double spf = std::round(ratio);
      if (std::fabs(ratio - spf) > 1e-3)
        warn("ANALOG:RATE " + fmt_g(*ar) + " Hz is not a whole multiple of the frame rate " + fmt_g(rate) + " Hz.");
      if (spf >= 0 && spf < 65536) {
        analog_spf = static_cast<std::size_t>(spf);
        analog_total = analog_used * analog_spf;
      }
    }
    if (analog_total != analog_total_h) {
      // Prefer the one that makes the data section a whole number of frames of the declared count.
      const std::size_t avail = size - data_offset;
      auto fits = [&](std::size_t total) {
        const std::size_t fb = points * point_bytes + total * word_bytes;
        return fb > 0 && avail / fb == (last_h >= first_h ? last_h - first_h + 1 : 0);
      };
      if (!fits(analog_total) && fits(analog_total_h)) {
        warn("The header's " + std::to_string(analog_total_h) + " analog samples per frame differ from ANALOG:USED x "
             "ANALOG:RATE/POINT:RATE = " + std::to_string(analog_total) + "; the data length agrees with the header, "
             "so using it.");
        analog_total = analog_total_h;
        analog_spf = analog_spf_h;
        if (analog_spf) analog_used = analog_total_h / analog_spf;
      } else {
        warn("The header's " + std::to_string(analog_total_h) + " analog samples per frame differ from ANALOG:USED x "
             "ANALOG:RATE/POINT:RATE = " + std::to_string(analog_total) + "; using the parameters.");
      }
    }
  }
  const std::size_t analog_bytes = analog_total * word_bytes;
  const std::size_t frame_bytes = points * point_bytes + analog_bytes;
  const std::size_t available = (size - data_offset) / frame_bytes;  // frame_bytes >= 8: points > 0

  // Frame count (§1.5 "Frame count and first frame"): parameters win, cross-checked with the data length.
  const std::size_t header_frames = last_h >= first_h ? last_h - first_h + 1 : 0;
  std::size_t frames = header_frames;
  std::string frames_source = "header";
  std::int64_t first_frame = static_cast<std::int64_t>(first_h);
  const Param* trial_start = params.find("TRIAL", "ACTUAL_START_FIELD");
  const Param* trial_end = params.find("TRIAL", "ACTUAL_END_FIELD");
  auto trial_value = [&](const Param* p, double msw_factor) -> std::optional<double> {
    if (!p) return std::nullopt;
    auto lo = params.number(*p, 0, true), hi = params.number(*p, 1, true);
    if (!lo || !hi) return std::nullopt;
    return *lo + *hi * msw_factor;
  };
  if (const Param* pf = params.find("POINT", "FRAMES")) {
    auto v = params.number(*pf, 0, true);
    if (v && is_whole_number(*v)) {
      frames = static_cast<std::size_t>(*v);
      frames_source = "POINT:FRAMES";
      if (frames == 65535) {
        auto ts = trial_value(trial_start, 65536), te = trial_value(trial_end, 65536);
        if (ts && te && *te >= *ts) {
          double n = *te - *ts + 1;
          if (n != static_cast<double>(available)) {  // c3d.org's "*65535" variant (§1.5)
            auto ts2 = trial_value(trial_start, 65535), te2 = trial_value(trial_end, 65535);
            if (ts2 && te2 && *te2 - *ts2 + 1 == static_cast<double>(available)) n = *te2 - *ts2 + 1;
          }
          frames = static_cast<std::size_t>(std::min(n, 1e15));
          frames_source = "TRIAL:ACTUAL_START_FIELD/ACTUAL_END_FIELD";
        } else if (auto lf = params.number("POINT", "LONG_FRAMES"); lf && is_whole_number(*lf)) {
          frames = static_cast<std::size_t>(std::min(*lf, 1e15));
          frames_source = "POINT:LONG_FRAMES";
        }
      }
    } else {
      warn("POINT:FRAMES is not a usable count; using the header's frame range.");
    }
  } else {
    warn("POINT:FRAMES is missing; using the header's frame range.");
  }
  if (frames != header_frames && !(frames > 65535 && last_h == 65535))
    warn("The header's frame range " + std::to_string(first_h) + ".." + std::to_string(last_h) + " (" +
         std::to_string(header_frames) + " frames) differs from " + frames_source + " (" + std::to_string(frames) +
         " frames); using " + frames_source + ".");
  if (frames > available + 1)
    // A file cut short. One missing frame is tolerated: real exports declare one frame more than they hold
    // (c3d.org Dance.c3d and Dance1.c3d); more means the file was truncated, and nothing of it is trusted.
    return fail("the file is truncated: " + frames_source + " says " + std::to_string(frames) +
                " frames but the data section holds only " + std::to_string(available) + " whole frames");
  if (frames > available) {
    warn(frames_source + " says " + std::to_string(frames) + " frames but the data section holds only " +
         std::to_string(available) + " whole frames; reading " + std::to_string(available) + ".");
    frames = available;
    frames_source += " (cut to the data length)";
  } else if (available > frames && size - (data_offset + frames * frame_bytes) >= 512) {  // not block padding
    warn("The data section holds " + std::to_string(available - frames) + " more whole frames than " +
         frames_source + " says; they are kept as trailing bytes.");
  }
  if (trial_start) {
    if (auto ts = trial_value(trial_start, 65536)) {
      if (first_h != 0 && *ts != static_cast<double>(first_h) && *ts <= 65535)
        warn("The header's first frame " + std::to_string(first_h) + " differs from TRIAL:ACTUAL_START_FIELD " +
             fmt_g(*ts, 12) + "; using TRIAL:ACTUAL_START_FIELD.");
      if (std::isfinite(*ts) && std::fabs(*ts) <= kMaxIntegerParam) first_frame = static_cast<std::int64_t>(*ts);
    }
  }

  // Units.
  {
    const auto u = params.strings("POINT", "UNITS");
    const std::string unit = u.empty() ? std::string() : lower_trim(u[0]);
    if (unit == "mm" || unit == "m" || unit == "cm") {
      rec.units = unit;
    } else if (unit.empty()) {
      rec.units = "mm";
      warn("POINT:UNITS is missing or empty; assuming mm.");
    } else {
      rec.units = "mm";
      warn("POINT:UNITS '" + (u.empty() ? std::string() : u[0]) + "' is not mm, cm or m; assuming mm.");
    }
  }

  // Manufacturer and labels (§1.4, §1.7: Motion Analysis keeps labels in DESCRIPTIONS).
  std::string manufacturer;
  {
    const auto c = params.strings("MANUFACTURER", "COMPANY");
    if (!c.empty()) manufacturer = c[0];
  }
  const bool motion_analysis = lower_trim(manufacturer).find("motionanalysis") != std::string::npos;
  {
    std::vector<std::string> labels = params.strings_continued("POINT", "LABELS");
    if (motion_analysis) {
      const auto desc = params.strings_continued("POINT", "DESCRIPTIONS");
      for (std::size_t k = 0; k < desc.size() && k < points; ++k) {
        if (k >= labels.size()) labels.resize(k + 1);
        if (!desc[k].empty()) labels[k] = desc[k];
      }
    }
    if (labels.size() < points)
      warn("POINT:LABELS has " + std::to_string(labels.size()) + " labels for " + std::to_string(points) +
           " points.");
    rec.marker_names.resize(points);
    std::size_t unnamed = 0;
    for (std::size_t k = 0; k < points; ++k) {
      std::string label = k < labels.size() ? labels[k] : std::string();
      if (label.empty()) {
        label = "unnamed_" + std::to_string(k + 1);
        ++unnamed;
      }
      rec.marker_names[k] = std::move(label);
    }
    if (unnamed)
      warn(std::to_string(unnamed) + " points have an empty label; they are named unnamed_<point number>.");
  }

  // Point data (§1.5).
  rec.rate_hz = rate;
  rec.first_frame = first_frame;
  rec.resize(frames, points);
  std::vector<std::uint8_t> word4(frames * points * word_bytes);
  std::vector<std::uint8_t> analog(frames * analog_bytes);
  std::vector<std::uint8_t> gap_xyz;
  const std::size_t xyz_bytes = 3 * word_bytes;
  std::size_t n_gaps = 0;
  for (std::size_t f = 0; f < frames; ++f) {
    const std::uint8_t* frame = bytes.data() + data_offset + f * frame_bytes;  // inside: f < available
    for (std::size_t m = 0; m < points; ++m) {
      const std::uint8_t* p = frame + m * point_bytes;
      double c[3];
      for (int a = 0; a < 3; ++a)
        c[a] = is_float ? get_f32(p + a * 4, proc) : static_cast<double>(get_i16(p + a * 2, proc)) * scale;
      const std::uint8_t* w = p + xyz_bytes;
      const std::int32_t wv = word4_value(w, is_float, proc);
      std::copy(w, w + word_bytes, word4.begin() + static_cast<std::ptrdiff_t>((f * points + m) * word_bytes));
      const bool finite = std::isfinite(c[0]) && std::isfinite(c[1]) && std::isfinite(c[2]);
      const bool gap = wv < 0 || !finite || (options.zero_is_gap && c[0] == 0 && c[1] == 0 && c[2] == 0) ||
                       (c[0] == 9999999.0 && c[1] == 9999999.0 && c[2] == 9999999.0);
      const std::size_t s = f * points + m;
      if (gap) {
        ++n_gaps;
        const bool zero_bytes = std::all_of(p, p + xyz_bytes, [](std::uint8_t b) { return b == 0; });
        if (wv >= 0 || !zero_bytes) {
          const auto idx = static_cast<std::uint32_t>(s);
          for (int i = 0; i < 4; ++i) gap_xyz.push_back(static_cast<std::uint8_t>((idx >> (8 * i)) & 0xFF));
          gap_xyz.insert(gap_xyz.end(), p, p + xyz_bytes);
        }
        continue;
      }
      rec.valid[s] = 1;
      for (int a = 0; a < 3; ++a) rec.xyz[s * 3 + a] = c[a];
    }
    const std::uint8_t* an = frame + points * point_bytes;
    std::copy(an, an + analog_bytes, analog.begin() + static_cast<std::ptrdiff_t>(f * analog_bytes));
  }
  if (frames * points > std::numeric_limits<std::uint32_t>::max() && !gap_xyz.empty())
    return fail("too many samples (over 2^32) for this reader");
  const std::size_t data_end = data_offset + frames * frame_bytes;

  // Events: header (§1.3, words 150-234) and the EVENT group (§1.4; TIMES are (minutes, seconds) pairs).
  std::size_t header_events = get_u16(hdr + 300, proc);
  if (header_events > 18) {
    warn("The header claims " + std::to_string(header_events) + " events (at most 18); reading 18.");
    header_events = 18;
  }
  for (std::size_t i = 0; i < header_events; ++i) {
    Event e;
    const std::uint8_t* l = hdr + 396 + 4 * i;
    e.label = rtrim(std::string(l, l + 4));
    e.time_s = get_f32(hdr + 304 + 4 * i, proc);
    e.source = "header";
    rec.events.push_back(std::move(e));
  }
  if (params.has_group("EVENT")) {
    const auto used = params.number("EVENT", "USED", 0, true);
    const Param* times = params.find("EVENT", "TIMES");
    const auto labels = params.strings_continued("EVENT", "LABELS");
    const auto contexts = params.strings_continued("EVENT", "CONTEXTS");
    if (used && *used > 0 && as_count(used) && times) {
      std::size_t n = *as_count(used);
      const std::size_t have = params.count(*times) / 2;
      if (have < n) {
        warn("EVENT:USED says " + std::to_string(n) + " events but EVENT:TIMES holds " + std::to_string(have) + ".");
        n = have;
      }
      for (std::size_t i = 0; i < n; ++i) {
        Event e;
        e.label = i < labels.size() ? labels[i] : std::string();
        e.context = i < contexts.size() ? contexts[i] : std::string();
        const double minutes = params.number(*times, 2 * i).value_or(0.0);
        const double seconds = params.number(*times, 2 * i + 1).value_or(0.0);
        e.time_s = minutes * 60.0 + seconds;
        e.source = "EVENT";
        rec.events.push_back(std::move(e));
      }
    }
  }

  // Properties (decoded facts, text).
  auto prop = [&](std::string k, std::string v) { rec.properties.emplace_back(std::move(k), std::move(v)); };
  prop("c3d.processor", processor_name(proc));
  prop("c3d.storage", is_float ? "float" : "integer");
  prop("c3d.point_scale", fmt_g(scale));
  prop("c3d.residual_scale", fmt_g(std::fabs(scale)));
  prop("c3d.point_rate", fmt_g(rate));
  prop("c3d.points", std::to_string(points));
  prop("c3d.analog_used", std::to_string(analog_used));
  prop("c3d.analog_rate", fmt_g(analog_rate));
  prop("c3d.analog_samples_per_frame", std::to_string(analog_spf));
  prop("c3d.first_frame", std::to_string(first_frame));
  prop("c3d.last_frame", std::to_string(first_frame + static_cast<std::int64_t>(frames) - 1));
  prop("c3d.frame_count", std::to_string(frames));
  prop("c3d.frame_count_source", frames_source);
  prop("c3d.parameter_block", std::to_string(param_block));
  prop("c3d.data_start_block", std::to_string(data_block));
  prop("c3d.leading_zero_bytes", std::to_string(zeros));
  {
    std::string g;
    for (const auto& s : params.section().groups) g += (g.empty() ? "" : ",") + s;
    prop("c3d.groups", g);
  }
  if (!manufacturer.empty()) prop("c3d.manufacturer", manufacturer);
  prop("c3d.header_events", std::to_string(header_events));
  prop("c3d.event_time_convention",
       "as stored: header event times in seconds from the first sample; EVENT:TIMES as minutes*60+seconds "
       "from frame 1 = 0.0 s (c3d.org)");
  prop("c3d.zero_is_gap", options.zero_is_gap ? "true" : "false");
  prop("c3d.gaps", std::to_string(n_gaps));

  // Attachments (see the top of this file).
  const auto span_of = [&](std::size_t from, std::size_t to) {
    return std::vector<std::uint8_t>(bytes.begin() + static_cast<std::ptrdiff_t>(from),
                                     bytes.begin() + static_cast<std::ptrdiff_t>(to));
  };
  rec.attachments.push_back(make_attachment("c3d.header", "C3D header block (512 bytes, verbatim)",
                                            span_of(zeros, zeros + 512)));
  if (param_offset > zeros + 512)
    rec.attachments.push_back(make_attachment("c3d.pre_parameters",
                                              "C3D bytes between the header block and the parameter section",
                                              span_of(zeros + 512, param_offset)));
  rec.attachments.push_back(make_attachment("c3d.parameters",
                                            "C3D parameter section up to the data start block (verbatim)",
                                            span_of(param_offset, data_offset)));
  rec.attachments.push_back(make_attachment(
      "c3d.point_word4", std::string("C3D 4th word (residual/camera mask) of every point sample, [frame][point], ") +
                             (is_float ? "4" : "2") + " raw bytes each",
      std::move(word4)));
  rec.attachments.push_back(make_attachment("c3d.analog", "C3D analog part of every frame, raw bytes",
                                            std::move(analog)));
  if (data_end < size)
    rec.attachments.push_back(make_attachment("c3d.trailing", "C3D bytes after the last frame (verbatim)",
                                              span_of(data_end, size)));
  if (!gap_xyz.empty())
    rec.attachments.push_back(make_attachment(
        "c3d.gap_xyz", "C3D raw X,Y,Z of non-canonical gap samples: [uint32 LE sample index][X,Y,Z raw bytes]",
        std::move(gap_xyz)));
  rec.source.format = "c3d";
  return rec;
}

}  // namespace mocarc
