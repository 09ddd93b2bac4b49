#include <array>

#include "codec/schemes.hpp"

namespace mocarc {

namespace {
// The default scheme comes first (scheme_names() promises it).
std::vector<const Scheme*> all_schemes() {
  return {&detail::mocarc_dct_scheme(), &detail::study_fft_scheme()};
}
}  // namespace

const Scheme* find_scheme(std::string_view name) {
  for (const Scheme* s : all_schemes())
    if (s->name() == name) return s;
  return nullptr;
}

std::vector<std::string> scheme_names() {
  std::vector<std::string> names;
  for (const Scheme* s : all_schemes()) names.emplace_back(s->name());
  return names;
}

}  // namespace mocarc
