// marker_sets.cpp: the links of the stick figure for marker sets in common use. A link is drawn only when both of
// its markers are in the recording, so partial or extended sets still get a figure.
#include <algorithm>
#include <cctype>
#include <map>
#include <string>
#include <vector>

#include "mocarc/report.hpp"

namespace mocarc {
namespace {

struct KnownSet {
  const char* name;
  std::vector<std::pair<const char*, const char*>> links;
};

// Left and right limbs are written once for "L" and mirrored, so the two sides cannot drift apart.
std::vector<std::pair<std::string, std::string>> mirrored(const std::vector<std::pair<const char*, const char*>>& left) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [a, b] : left) {
    out.emplace_back(a, b);
    std::string ra(a), rb(b);
    if (!ra.empty() && ra[0] == 'L') ra[0] = 'R';
    if (!rb.empty() && rb[0] == 'L') rb[0] = 'R';
    out.emplace_back(ra, rb);
  }
  return out;
}

// Head, trunk and arms are the same in the CMU set and in Plug-in Gait (CMU writes the back marker RBAC, PiG RBAK).
std::vector<std::pair<std::string, std::string>> upper_body(const char* back) {
  std::vector<std::pair<std::string, std::string>> out = {
      {"LFHD", "RFHD"}, {"RFHD", "RBHD"}, {"RBHD", "LBHD"}, {"LBHD", "LFHD"}, {"C7", "LBHD"}, {"C7", "RBHD"},
      {"CLAV", "LFHD"}, {"CLAV", "RFHD"}, {"C7", "T10"},    {"CLAV", "STRN"}, {"T10", back},    {"C7", "CLAV"},
  };
  auto arms = mirrored({{"C7", "LSHO"}, {"CLAV", "LSHO"}, {"LSHO", "LUPA"}, {"LUPA", "LELB"}, {"LELB", "LFRM"},
                        {"LFRM", "LWRA"}, {"LFRM", "LWRB"}, {"LWRA", "LWRB"}, {"LWRA", "LFIN"}, {"LWRB", "LFIN"},
                        // Without the upper-arm and forearm markers, join the joints directly.
                        {"LSHO", "LELB"}, {"LELB", "LWRA"}, {"LELB", "LWRB"}});
  out.insert(out.end(), arms.begin(), arms.end());
  return out;
}

struct NamedLinks {
  std::string name;
  std::vector<std::pair<std::string, std::string>> links;
};

const std::vector<NamedLinks>& known_sets() {
  static const std::vector<NamedLinks> sets = [] {
    std::vector<NamedLinks> s;
    {
      NamedLinks cmu{"CMU 41-marker", upper_body("RBAC")};
      std::vector<std::pair<std::string, std::string>> pelvis = {
          {"LFWT", "RFWT"}, {"RFWT", "RBWT"}, {"RBWT", "LBWT"}, {"LBWT", "LFWT"},
          {"T10", "LBWT"},  {"T10", "RBWT"},  {"STRN", "LFWT"}, {"STRN", "RFWT"}};
      auto legs = mirrored({{"LFWT", "LTHI"}, {"LBWT", "LTHI"}, {"LTHI", "LKNE"}, {"LKNE", "LSHN"}, {"LSHN", "LANK"},
                            {"LANK", "LHEE"}, {"LHEE", "LMT5"}, {"LMT5", "LTOE"}, {"LANK", "LTOE"}, {"LHEE", "LTOE"}});
      cmu.links.insert(cmu.links.end(), pelvis.begin(), pelvis.end());
      cmu.links.insert(cmu.links.end(), legs.begin(), legs.end());
      s.push_back(std::move(cmu));
    }
    {
      NamedLinks pig{"Vicon Plug-in Gait", upper_body("RBAK")};
      std::vector<std::pair<std::string, std::string>> pelvis = {
          {"LASI", "RASI"}, {"RASI", "RPSI"}, {"RPSI", "LPSI"}, {"LPSI", "LASI"}, {"SACR", "LASI"}, {"SACR", "RASI"},
          {"T10", "LPSI"},  {"T10", "RPSI"},  {"T10", "SACR"},  {"STRN", "LASI"}, {"STRN", "RASI"}};
      auto legs = mirrored({{"LASI", "LTHI"}, {"LTHI", "LKNE"}, {"LKNE", "LTIB"}, {"LTIB", "LANK"}, {"LANK", "LHEE"},
                            {"LHEE", "LTOE"}, {"LANK", "LTOE"}});
      pig.links.insert(pig.links.end(), pelvis.begin(), pelvis.end());
      pig.links.insert(pig.links.end(), legs.begin(), legs.end());
      s.push_back(std::move(pig));
    }
    {
      // The OpenSim example gait set (subject01_walk1.trc and friends): dotted names, sides as "R." / "L.".
      NamedLinks os{"OpenSim gait", {}};
      const std::vector<std::pair<const char*, const char*>> side = {
          {"L.ASIS", "L.Thigh.Upper"}, {"L.Thigh.Upper", "L.Thigh.Front"}, {"L.Thigh.Front", "L.Shank.Upper"},
          {"L.Shank.Upper", "L.Shank.Front"}, {"L.Shank.Front", "L.Heel"}, {"L.Heel", "L.Midfoot.Lat"},
          {"L.Midfoot.Lat", "L.Toe.Tip"}, {"L.Heel", "L.Toe.Tip"}, {"L.Acromium", "L.Bicep"},
          {"L.Bicep", "L.Elbow"}, {"L.Elbow", "L.Wrist.Lat"}, {"L.Elbow", "L.Wrist.Med"},
          {"L.Wrist.Lat", "L.Wrist.Med"}, {"Sternum", "L.Acromium"}, {"Sternum", "L.ASIS"},
          {"V.Sacral", "L.ASIS"}, {"L.Temple", "Top.Head"}};
      for (const auto& [a, b] : side) {
        std::string ra(a), rb(b);
        if (ra.rfind("L.", 0) == 0) ra[0] = 'R';
        if (rb.rfind("L.", 0) == 0) rb[0] = 'R';
        os.links.emplace_back(a, b);
        os.links.emplace_back(ra, rb);
      }
      os.links.emplace_back("L.ASIS", "R.ASIS");
      os.links.emplace_back("L.Acromium", "R.Acromium");
      os.links.emplace_back("L.Temple", "R.Temple");
      s.push_back(std::move(os));
    }
    return s;
  }();
  return sets;
}

}  // namespace

std::string normalized_marker_name(std::string_view name) {
  // Vicon and CMU files prefix labels with the subject ("Male:LFWT"); the set is known by what follows.
  const auto colon = name.rfind(':');
  if (colon != std::string_view::npos) name = name.substr(colon + 1);
  while (!name.empty() && std::isspace(static_cast<unsigned char>(name.front()))) name.remove_prefix(1);
  while (!name.empty() && std::isspace(static_cast<unsigned char>(name.back()))) name.remove_suffix(1);
  std::string out(name);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

StickFigure stick_figure_for(const std::vector<std::string>& marker_names) {
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < marker_names.size(); ++i) index.emplace(normalized_marker_name(marker_names[i]), i);

  StickFigure best;
  for (const auto& set : known_sets()) {
    StickFigure f{set.name, {}};
    for (const auto& [a, b] : set.links) {
      const auto ia = index.find(normalized_marker_name(a));
      const auto ib = index.find(normalized_marker_name(b));
      if (ia == index.end() || ib == index.end() || ia->second == ib->second) continue;
      const std::pair<std::size_t, std::size_t> link{std::min(ia->second, ib->second), std::max(ia->second, ib->second)};
      if (std::find(f.links.begin(), f.links.end(), link) == f.links.end()) f.links.push_back(link);
    }
    if (f.links.size() > best.links.size()) best = std::move(f);
  }
  // A handful of chance matches would draw a misleading figure; points alone are honest.
  if (best.links.size() < 5) return {};
  return best;
}

}  // namespace mocarc
