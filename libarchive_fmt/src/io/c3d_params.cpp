// c3d_params.cpp: the parameter-section walker shared by the C3D reader and writer (FORMATS.md §1.4).
#include <algorithm>
#include <cctype>
#include <cstdlib>

#include "io/c3d_detail.hpp"

namespace mocarc::c3d_detail {

namespace {

std::string upper(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return s;
}

}  // namespace

ParamSection parse_param_section(const std::vector<std::uint8_t>& sec, std::size_t limit, Processor proc) {
  ParamSection out;
  out.proc = proc;
  const std::size_t end = std::min(limit, sec.size());
  std::string group_of_id[129];  // index = |id| (1..128)
  struct Pending {
    int id;
    Param p;
  };
  std::vector<Pending> pending;
  std::size_t pos = 4;  // after the 4-byte parameter header (§1.4)
  while (pos + 2 <= end) {
    const int name_len_raw = static_cast<std::int8_t>(sec[pos]);
    const int id = static_cast<std::int8_t>(sec[pos + 1]);
    if (name_len_raw == 0 || id == 0) break;  // the end marker (§1.4)
    const std::size_t name_len = static_cast<std::size_t>(std::abs(name_len_raw));
    const std::size_t name_end = pos + 2 + name_len;
    if (name_end + 2 > end) {
      out.notes.push_back("a parameter record runs past the end of the parameter section");
      break;
    }
    const std::string name = upper(std::string(sec.begin() + static_cast<std::ptrdiff_t>(pos + 2),
                                               sec.begin() + static_cast<std::ptrdiff_t>(name_end)));
    const std::size_t offset = get_u16(&sec[name_end], proc);
    const std::size_t next = offset == 0 ? end : name_end + offset;
    if (id < 0) {
      group_of_id[-id] = name;
      out.groups.push_back(name);
    } else {
      std::size_t q = name_end + 2;
      if (q + 2 > end) {
        out.notes.push_back("parameter " + name + " is cut off by the end of the parameter section");
        break;
      }
      Param p;
      p.name = name;
      p.type = static_cast<std::int8_t>(sec[q]);
      const std::size_t ndims = sec[q + 1];
      q += 2;
      if (q + ndims > end) {
        out.notes.push_back("parameter " + name + " is cut off by the end of the parameter section");
        break;
      }
      std::size_t count = 1;
      for (std::size_t d = 0; d < ndims; ++d) {
        p.dims.push_back(sec[q + d]);
        count *= sec[q + d];  // at most 255^7 < 2^56: no overflow
      }
      q += ndims;
      const int esize = std::abs(p.type);
      if (esize != 1 && esize != 2 && esize != 4) {
        out.notes.push_back("parameter " + name + " has an unknown element type " + std::to_string(p.type));
      } else if (count > end || q + count * static_cast<std::size_t>(esize) > end) {
        out.notes.push_back("parameter " + name + " claims more data than the parameter section holds");
      } else {
        p.data_offset = q;
        p.data_size = count * static_cast<std::size_t>(esize);
        pending.push_back({id, std::move(p)});
      }
    }
    if (offset == 0) break;  // the last record (§1.4)
    pos = next;
  }
  for (auto& [id, p] : pending) {
    p.group = group_of_id[id];
    if (p.group.empty()) out.notes.push_back("parameter " + p.name + " belongs to no group record (id " +
                                             std::to_string(id) + ")");
    out.params.push_back(std::move(p));
  }
  return out;
}

const Param* Params::find(const std::string& group, const std::string& name) const {
  for (const auto& p : ps_.params)
    if (p.group == group && p.name == name) return &p;
  return nullptr;
}

bool Params::has_group(const std::string& group) const {
  return std::find(ps_.groups.begin(), ps_.groups.end(), group) != ps_.groups.end();
}

std::size_t Params::count(const Param& p) const {
  const int esize = std::abs(p.type);
  return esize == 0 ? 0 : p.data_size / static_cast<std::size_t>(esize);
}

std::optional<double> Params::number(const Param& p, std::size_t i, bool as_unsigned) const {
  const std::size_t esize = static_cast<std::size_t>(std::abs(p.type));
  if (p.type == -1 || esize == 0 || (i + 1) * esize > p.data_size) return std::nullopt;
  const std::size_t at = p.data_offset + i * esize;
  if (at + esize > bytes_.size()) return std::nullopt;
  const std::uint8_t* b = &bytes_[at];
  switch (p.type) {
    case 1: return static_cast<double>(b[0]);
    case 2: return as_unsigned ? static_cast<double>(get_u16(b, ps_.proc)) : static_cast<double>(get_i16(b, ps_.proc));
    case 4: return get_f32(b, ps_.proc);
    default: return std::nullopt;
  }
}

std::optional<double> Params::number(const std::string& g, const std::string& n, std::size_t i,
                                     bool as_unsigned) const {
  const Param* p = find(g, n);
  if (!p) return std::nullopt;
  return number(*p, i, as_unsigned);
}

std::vector<std::string> Params::strings(const Param& p) const {
  std::vector<std::string> out;
  if (p.type != -1 || p.data_offset + p.data_size > bytes_.size()) return out;
  auto text = [&](std::size_t from, std::size_t len) {
    const auto b = bytes_.begin() + static_cast<std::ptrdiff_t>(p.data_offset + from);
    return rtrim(std::string(b, b + static_cast<std::ptrdiff_t>(len)));
  };
  if (p.dims.size() <= 1) {
    out.push_back(text(0, p.data_size));
    return out;
  }
  const std::size_t len = static_cast<std::size_t>(p.dims[0]);
  if (len == 0) return out;
  const std::size_t n = p.data_size / len;
  for (std::size_t i = 0; i < n; ++i) out.push_back(text(i * len, len));
  return out;
}

std::vector<std::string> Params::strings(const std::string& g, const std::string& n) const {
  const Param* p = find(g, n);
  return p ? strings(*p) : std::vector<std::string>{};
}

std::vector<std::string> Params::strings_continued(const std::string& g, const std::string& n) const {
  std::vector<std::string> out = strings(g, n);
  for (int k = 2; k < 1000; ++k) {
    const Param* p = find(g, n + std::to_string(k));
    if (!p) break;
    auto more = strings(*p);
    out.insert(out.end(), more.begin(), more.end());
  }
  return out;
}

double choose_scale(const Params& params, const std::uint8_t* header, Processor proc, bool* from_params) {
  const auto s = params.number("POINT", "SCALE");
  if (s && std::isfinite(*s) && *s != 0.0) {
    if (from_params) *from_params = true;
    return *s;
  }
  if (from_params) *from_params = false;
  return get_f32(header + 12, proc);  // header words 7-8 (§1.3)
}

}  // namespace mocarc::c3d_detail
