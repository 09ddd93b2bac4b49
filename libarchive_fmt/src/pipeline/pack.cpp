#include <chrono>
#include <cmath>
#include <cstdio>

#include "mocarc/c3d.hpp"
#include "mocarc/pipeline.hpp"
#include "mocarc/timing.hpp"

namespace mocarc {

bool Comparison::within(const UserTarget& t) const {
  if (!same_shape || !same_gaps) return false;
  return t.kind == TargetKind::max_abs_error ? max_abs_error_mm <= t.value : max_error_rate <= t.value;
}

Comparison compare_recordings(const Recording& original, const Recording& decoded) {
  Comparison c;
  const std::size_t nm = original.n_markers();
  if (decoded.n_markers() != nm || decoded.n_frames != original.n_frames || decoded.marker_names != original.marker_names) {
    c.same_shape = false;
    c.mismatch = "markers or frame count differ (original " + std::to_string(nm) + " markers x " +
                 std::to_string(original.n_frames) + " frames, archive " + std::to_string(decoded.n_markers()) +
                 " x " + std::to_string(decoded.n_frames) + ")";
    return c;
  }
  const double mm = millimetres_per_unit(original.units);
  const double mm_decoded = millimetres_per_unit(decoded.units);
  c.per_marker.resize(nm);
  std::vector<std::size_t> counts(nm * 3, 0);
  for (std::size_t f = 0; f < original.n_frames; ++f)
    for (std::size_t m = 0; m < nm; ++m) {
      const bool vo = original.is_valid(f, m), vd = decoded.is_valid(f, m);
      if (vo != vd) {
        if (c.same_gaps)
          c.mismatch = "gaps differ first at frame " + std::to_string(f) + ", marker " + original.marker_names[m];
        c.same_gaps = false;
        continue;
      }
      if (!vo) continue;
      for (int a = 0; a < 3; ++a) {
        // Compare in mm so that an original in metres and an output in mm agree.
        const double x = original.at(f, m, a) * mm, d = decoded.at(f, m, a) * mm_decoded;
        const double err = std::fabs(d - x);
        MarkerErrors& e = c.per_marker[m];
        e.max_abs_error_mm[a] = std::max(e.max_abs_error_mm[a], std::isfinite(err) ? err : INFINITY);
        // Eq. 2, leaving out coordinates of exactly 0 where it is undefined (spec/FORMAT.md §3.6).
        if (x != 0) {
          e.error_rate[a] += err / std::fabs(x);
          ++counts[m * 3 + a];
        }
      }
    }
  for (std::size_t m = 0; m < nm; ++m)
    for (int a = 0; a < 3; ++a) {
      MarkerErrors& e = c.per_marker[m];
      if (counts[m * 3 + a]) e.error_rate[a] /= static_cast<double>(counts[m * 3 + a]);
      c.max_abs_error_mm = std::max(c.max_abs_error_mm, e.max_abs_error_mm[a]);
      c.max_error_rate = std::max(c.max_error_rate, e.error_rate[a]);
    }
  return c;
}

namespace {

template <class T>
void release(std::vector<T>& v) {
  std::vector<T>().swap(v);
}

}  // namespace

Result<PackResult> pack_recording(const Recording& rec, const std::string& tmp_path, const PackSettings& s) {
  const Scheme* scheme = find_scheme(s.scheme);
  if (!scheme) return usage_error("unknown scheme '" + s.scheme + "'");
  const std::string& name = rec.source.file_name;
  EncodeOptions eo;
  eo.window = s.window;
  eo.overlap = s.overlap;
  eo.select = s.select;
  eo.threads = std::max(1u, s.threads);
  // The encoder measures its errors on its own reconstruction (the decoder's arithmetic on the coded symbols):
  // the bound is enforced below on the decode of the file written, by unpack's decoder (spec §5).
  eo.check_by_decoding = false;
  eo.keep_decoded = false;  // the container needs only the decoded sums (spec §8.2)
  // The codec works in the recording's units; the bound is in mm. A C3D with integer storage is
  // re-quantised when unpacked to C3D, so that rounding is taken off the bound first.
  const double mm_per_unit = millimetres_per_unit(rec.units);
  const double write_rounding_mm = c3d_write_rounding(rec) * mm_per_unit;
  UserTarget check = s.target;
  if (s.target.kind == TargetKind::max_abs_error) {
    check.value = s.target.value - write_rounding_mm;
    if (!(check.value > 0))
      return usage_error(name + ": a bound of " + std::to_string(s.target.value) +
                         " mm is finer than the file's own integer resolution (" + std::to_string(2 * write_rounding_mm) + " mm)");
    eo.target = {TargetKind::max_abs_error, check.value / mm_per_unit};
  } else {
    eo.target = {TargetKind::max_error_rate, s.target.value};
  }
  const auto t0 = std::chrono::steady_clock::now();
  timing::Scope t_channels("pack: channels");
  ChannelSet channels = channels_from_recording(rec);
  t_channels.stop();
  timing::Scope t_encode("pack: encode");
  auto encoded = scheme->encode(channels, eo);
  if (!encoded) return Error{encoded.error().kind, name + ": " + encoded.error().message};
  // Recording-sized buffers are released as soon as they are done with, so that the check's decode below
  // reuses their memory (malloc keeps it, main.cpp) instead of faulting in fresh pages (with the other steps of
  // bench/README.md "Memory of pack": resident memory of a pack of choreonet/14 48 -> 35 MB).
  release(channels.x);
  release(channels.valid);
  const double encode_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  t_encode.stop();
  timing::Scope t_write("pack: write archive");

  ArchiveWriteInfo info;
  info.target = s.target;
  info.metadata = s.metadata;
  info.writer = s.writer;
  MOCARC_TRY(write_archive(tmp_path, rec, *encoded, info));
  t_write.stop();
  auto fail = [&](const std::string& why) -> Error {
    std::remove(tmp_path.c_str());
    return verification_error(why);
  };
  // The promise (spec §5): decode the file just written, as unpack does, and check every present sample.
  PackResult out;
  {
    timing::Scope t_open("pack: check: open");
    auto reader = ArchiveReader::open(tmp_path);
    if (!reader) return fail("the archive just written cannot be read back: " + reader.error().message);
    t_open.stop();
    timing::Scope t_decode("pack: check: decode");
    auto decoded = reader->decode();
    if (!decoded) return fail("the archive just written cannot be decoded: " + decoded.error().message);
    t_decode.stop();
    timing::Scope t_compare("pack: check: compare");
    out.checked = compare_recordings(rec, *decoded);
    t_compare.stop();
    out.summary = reader->summary();
    timing::Scope t_fixity("pack: check: fixity");
    // The fixity parts (spec §8) as verify will check them: the per-object digests, read back from the file,
    // and the decoded-content sums against this decode.
    std::vector<IntegrityCheck> checks = ArchiveReader::check_file_digests(tmp_path);
    auto sums = reader->check_decoded(*decoded);
    checks.insert(checks.end(), sums.begin(), sums.end());
    for (const auto& c : checks)
      if (!c.ok) return fail("the archive just written does not verify: " + c.message);
    t_fixity.stop();
  }
  if (!out.checked.same_shape || !out.checked.same_gaps)
    return fail("the decoded archive differs from the recording: " + out.checked.mismatch);
  if (!out.checked.within(check))
    return fail("the decoded archive exceeds the bound (max error " + std::to_string(out.checked.max_abs_error_mm) +
                " mm, max error rate " + std::to_string(out.checked.max_error_rate) + "); nothing was written");
  out.encode_seconds = encode_seconds;
  return out;
}

}  // namespace mocarc
