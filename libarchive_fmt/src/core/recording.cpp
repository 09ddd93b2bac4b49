#include "mocarc/recording.hpp"

namespace mocarc {

void Recording::resize(std::size_t frames, std::size_t markers) {
  n_frames = frames;
  if (marker_names.size() != markers) marker_names.resize(markers);
  xyz.assign(frames * markers * 3, std::numeric_limits<double>::quiet_NaN());
  valid.assign(frames * markers, 0);
}

const Attachment* Recording::find_attachment(const std::string& name) const {
  for (const auto& a : attachments)
    if (a.name == name) return &a;
  return nullptr;
}

const std::string* Recording::find_property(const std::string& key) const {
  for (const auto& [k, v] : properties)
    if (k == key) return &v;
  return nullptr;
}

double millimetres_per_unit(const std::string& units) {
  if (units == "mm") return 1.0;
  if (units == "cm") return 10.0;
  if (units == "m") return 1000.0;
  return 0.0;
}

bool recording_is_consistent(const Recording& rec, std::string* why) {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  const std::size_t nm = rec.n_markers();
  if (rec.xyz.size() != rec.n_frames * nm * 3) return fail("coordinate array size does not match frames x markers");
  if (rec.valid.size() != rec.n_frames * nm) return fail("gap mask size does not match frames x markers");
  if (!(rec.rate_hz > 0) || !std::isfinite(rec.rate_hz)) return fail("frame rate is not a positive number");
  if (millimetres_per_unit(rec.units) == 0) return fail("units are not mm, cm or m");
  for (std::size_t i = 0; i < rec.valid.size(); ++i) {
    if (!rec.valid[i]) continue;
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(rec.xyz[i * 3 + a])) return fail("a sample marked present has a non-finite coordinate");
  }
  return true;
}

}  // namespace mocarc
