// Fixity digests (spec/FORMAT.md §8): one SHA-256 per group and dataset over a canonical serialisation of
// its attributes, its link names (groups) or its shape, type and data (datasets).
#include "container/fixity.hpp"

#include <openssl/evp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <set>
#include <string>

#include "container/h5.hpp"
#include "mocarc/codec.hpp"

namespace mocarc::fixity {

namespace {

// Incremental SHA-256 with the little-endian helpers of the serialisation.
class Hasher {
 public:
  Hasher() : ctx_(EVP_MD_CTX_new(), EVP_MD_CTX_free) { EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr); }
  void bytes(const void* p, std::size_t n) {
    if (n) EVP_DigestUpdate(ctx_.get(), p, n);
  }
  void u8(std::uint8_t v) { bytes(&v, 1); }
  void u64(std::uint64_t v) {
    std::uint8_t b[8];
    for (int i = 0; i < 8; ++i) b[i] = static_cast<std::uint8_t>(v >> (8 * i));
    bytes(b, 8);
  }
  void text(const std::string& s) {
    u64(s.size());
    bytes(s.data(), s.size());
  }
  Digest digest() {
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned int n = 0;
    EVP_DigestFinal_ex(ctx_.get(), md, &n);
    Digest out{};
    std::memcpy(out.data(), md, std::min<std::size_t>(n, out.size()));
    return out;
  }

 private:
  std::unique_ptr<EVP_MD_CTX, void (*)(EVP_MD_CTX*)> ctx_;
};

Error damaged(const std::string& path, const std::string& what) { return verification_error(path + ": " + what); }

Result<std::vector<std::string>> sorted_attr_names(hid_t obj, const std::string& path) {
  H5O_info_t info;
  if (H5Oget_info2(obj, &info, H5O_INFO_NUM_ATTRS) < 0) return damaged(path, "attributes cannot be listed");
  if (info.num_attrs > 100000) return damaged(path, "implausibly many attributes");
  std::vector<std::string> names;
  for (hsize_t i = 0; i < info.num_attrs; ++i) {
    const ssize_t len = H5Aget_name_by_idx(obj, ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
    if (len < 0 || len > 65535) return damaged(path, "an attribute name cannot be read");
    std::string name(static_cast<std::size_t>(len) + 1, '\0');
    if (H5Aget_name_by_idx(obj, ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(), name.size(), H5P_DEFAULT) < 0)
      return damaged(path, "an attribute name cannot be read");
    name.resize(static_cast<std::size_t>(len));
    if (name != kAttr) names.push_back(std::move(name));
  }
  std::sort(names.begin(), names.end());
  return names;
}

// Attribute value (spec §8.1): 'S' text, 'I' integer, 'F' real, 'R' anything else as stored.
Status hash_attr(hid_t obj, const std::string& path, const std::string& name, Hasher& h) {
  const std::string where = path + " attribute '" + name + "'";
  h5::Handle a(H5Aopen(obj, name.c_str(), H5P_DEFAULT));
  if (!a.valid()) return damaged(path, "attribute '" + name + "' cannot be opened");
  h5::Handle ft(H5Aget_type(a.get()));
  h5::Handle sp(H5Aget_space(a.get()));
  if (!ft.valid() || !sp.valid()) return damaged(path, "attribute '" + name + "' cannot be read");
  const hssize_t np = H5Sget_simple_extent_npoints(sp.get());
  const H5T_class_t cls = H5Tget_class(ft.get());
  const std::size_t size = H5Tget_size(ft.get());
  if (np < 0 || size == 0 || size > (1u << 24)) return damaged(path, "attribute '" + name + "' has an implausible size");
  h.text(name);
  if (np == 1 && cls == H5T_STRING) {
    h.u8('S');
    if (H5Tis_variable_str(ft.get()) > 0) {
      h5::Handle mt(H5Tcopy(H5T_C_S1));
      H5Tset_size(mt.get(), H5T_VARIABLE);
      H5Tset_cset(mt.get(), H5Tget_cset(ft.get()));
      char* p = nullptr;
      if (H5Aread(a.get(), mt.get(), &p) < 0) return damaged(path, "attribute '" + name + "' cannot be read");
      const std::string s = p ? p : "";
      if (p) H5free_memory(p);
      h.text(s);
    } else {
      std::string s(size, '\0');
      h5::Handle mt(H5Tcopy(ft.get()));
      if (H5Aread(a.get(), mt.get(), s.data()) < 0) return damaged(path, "attribute '" + name + "' cannot be read");
      s.resize(strnlen(s.data(), size));
      h.text(s);
    }
    return {};
  }
  if (np == 1 && cls == H5T_INTEGER) {
    const bool is_signed = H5Tget_sign(ft.get()) == H5T_SGN_2;
    h.u8('I');
    h.u8(static_cast<std::uint8_t>(size));
    h.u8(is_signed ? 1 : 0);
    std::uint64_t v = 0;
    if (is_signed) {
      std::int64_t s = 0;
      if (H5Aread(a.get(), H5T_NATIVE_INT64, &s) < 0) return damaged(path, "attribute '" + name + "' cannot be read");
      v = static_cast<std::uint64_t>(s);
    } else if (H5Aread(a.get(), H5T_NATIVE_UINT64, &v) < 0) {
      return damaged(path, "attribute '" + name + "' cannot be read");
    }
    h.u64(v);
    return {};
  }
  if (np == 1 && cls == H5T_FLOAT) {
    h.u8('F');
    h.u8(static_cast<std::uint8_t>(size));
    double d = 0;
    if (H5Aread(a.get(), H5T_NATIVE_DOUBLE, &d) < 0) return damaged(path, "attribute '" + name + "' cannot be read");
    std::uint64_t bits = 0;
    std::memcpy(&bits, &d, 8);
    h.u64(bits);
    return {};
  }
  // Anything else (arrays, compounds): the bytes as stored. mocarc writes none.
  if (cls == H5T_VLEN || H5Tis_variable_str(ft.get()) > 0 || H5Tdetect_class(ft.get(), H5T_VLEN) > 0 ||
      H5Tdetect_class(ft.get(), H5T_REFERENCE) > 0)
    return damaged(path, "attribute '" + name + "' has a type the fixity digest does not cover");
  const std::uint64_t total = static_cast<std::uint64_t>(np) * size;
  if (total > (1u << 24)) return damaged(path, "attribute '" + name + "' is implausibly large");
  std::vector<unsigned char> raw(static_cast<std::size_t>(total));
  h5::Handle mt(H5Tcopy(ft.get()));
  if (total && H5Aread(a.get(), mt.get(), raw.data()) < 0) return damaged(path, "attribute '" + name + "' cannot be read");
  h.u8('R');
  h.u8(static_cast<std::uint8_t>(cls));
  h.u64(size);
  h.u64(static_cast<std::uint64_t>(np));
  h.bytes(raw.data(), raw.size());
  return {};
}

Status hash_dataset_data(hid_t d, const std::string& path, std::uint64_t file_bytes, Hasher& h) {
  h5::Handle ft(H5Dget_type(d));
  h5::Handle sp(H5Dget_space(d));
  if (!ft.valid() || !sp.valid()) return damaged(path, "type or shape cannot be read");
  const H5T_class_t cls = H5Tget_class(ft.get());
  const std::size_t size = H5Tget_size(ft.get());
  const int rank = H5Sget_simple_extent_ndims(sp.get());
  if (rank < 0 || rank > 8) return damaged(path, "has an unsupported shape");
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0) H5Sget_simple_extent_dims(sp.get(), dims.data(), nullptr);
  const bool vlen_str = cls == H5T_STRING && H5Tis_variable_str(ft.get()) > 0;
  if (!(cls == H5T_INTEGER || cls == H5T_FLOAT || cls == H5T_STRING || cls == H5T_COMPOUND) ||
      (cls == H5T_COMPOUND && (H5Tdetect_class(ft.get(), H5T_VLEN) > 0 || H5Tdetect_class(ft.get(), H5T_REFERENCE) > 0)))
    return damaged(path, "has an element type the fixity digest does not cover");
  if (size == 0 || size > (1u << 20)) return damaged(path, "has an implausible element size");
  // Elements, guarded against a lying dataspace: mocarc stores no compressed data outside the segments
  // (which are already compressed bytes), so no dataset holds more bytes than the file.
  std::uint64_t n = 1;
  const std::uint64_t limit = 2 * file_bytes + (1u << 20);
  for (hsize_t x : dims) {
    if (x != 0 && n > limit / x) return damaged(path, "claims more data than the file holds");
    n *= x;
  }
  const std::uint64_t elem_bytes = vlen_str ? sizeof(char*) : size;
  if (n > limit / elem_bytes) return damaged(path, "claims more data than the file holds");
  if (!h5::chunks_plausible(d, file_bytes, limit)) return damaged(path, "has a chunk larger than, or outside, the file");

  const bool is_signed = cls == H5T_INTEGER && H5Tget_sign(ft.get()) == H5T_SGN_2;
  h.u8(static_cast<std::uint8_t>(cls));
  h.u64(vlen_str ? 0 : size);
  h.u8(is_signed ? 1 : 0);
  h.u8(static_cast<std::uint8_t>(rank));
  for (hsize_t x : dims) h.u64(x);
  if (n == 0) return {};

  h5::Handle mt;
  if (vlen_str) {
    mt = h5::Handle(H5Tcopy(H5T_C_S1));
    H5Tset_size(mt.get(), H5T_VARIABLE);
    H5Tset_cset(mt.get(), H5Tget_cset(ft.get()));
  } else {
    mt = h5::Handle(H5Tcopy(ft.get()));
    if (cls == H5T_INTEGER || cls == H5T_FLOAT) H5Tset_order(mt.get(), H5T_ORDER_LE);
  }
  // Read in slabs of whole rows (dim 0), at most ~16 MiB each.
  const std::uint64_t rows = rank == 0 ? 1 : dims[0];
  const std::uint64_t row_elems = rows ? n / rows : 0;
  const std::uint64_t rows_per_slab = std::max<std::uint64_t>(1, (16u << 20) / std::max<std::uint64_t>(1, row_elems * elem_bytes));
  std::vector<unsigned char> buf;
  for (std::uint64_t r0 = 0; r0 < rows; r0 += rows_per_slab) {
    const std::uint64_t nr = std::min(rows_per_slab, rows - r0);
    const std::uint64_t ne = nr * row_elems;
    buf.assign(static_cast<std::size_t>(ne * elem_bytes), 0);
    h5::Handle fsp(H5Scopy(sp.get()));
    h5::Handle msp;
    if (rank > 0) {
      std::vector<hsize_t> start(dims.size(), 0), count = dims;
      start[0] = r0;
      count[0] = nr;
      H5Sselect_hyperslab(fsp.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr);
      const hsize_t m = ne;
      msp = h5::Handle(H5Screate_simple(1, &m, nullptr));
    } else {
      msp = h5::Handle(H5Screate(H5S_SCALAR));
    }
    if (H5Dread(d, mt.get(), msp.get(), fsp.get(), h5::transfer_plist(), buf.data()) < 0)
      return damaged(path, "cannot be read (" + h5::error_stack_text() + ")");
    if (vlen_str) {
      auto* ptrs = reinterpret_cast<char**>(buf.data());
      for (std::uint64_t i = 0; i < ne; ++i) {
        const std::string s = ptrs[i] ? ptrs[i] : "";
        h.text(s);
      }
      H5Dvlen_reclaim(mt.get(), msp.get(), H5P_DEFAULT, buf.data());
    } else {
      h.bytes(buf.data(), buf.size());
    }
  }
  return {};
}

}  // namespace

Result<std::vector<ObjectEntry>> walk(hid_t file) {
  std::vector<ObjectEntry> out;
  std::set<haddr_t> seen;
  // Explicit stack: (path, depth).
  std::vector<std::pair<std::string, int>> stack{{"/", 0}};
  out.push_back({"/", true});
  {
    H5O_info_t info;
    if (H5Oget_info_by_name2(file, "/", &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0) return damaged("/", "cannot be read");
    seen.insert(info.addr);
  }
  while (!stack.empty()) {
    auto [path, depth] = stack.back();
    stack.pop_back();
    h5::Handle g(H5Gopen2(file, path.c_str(), H5P_DEFAULT));
    if (!g.valid()) return damaged(path, "group cannot be opened");
    H5G_info_t gi;
    if (H5Gget_info(g.get(), &gi) < 0) return damaged(path, "links cannot be listed");
    if (gi.nlinks > kMaxObjects) return damaged(path, "implausibly many links");
    std::vector<std::string> names;
    for (hsize_t i = 0; i < gi.nlinks; ++i) {
      const ssize_t len = H5Lget_name_by_idx(g.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
      if (len <= 0 || len > 65535) return damaged(path, "a link name cannot be read");
      std::string name(static_cast<std::size_t>(len) + 1, '\0');
      if (H5Lget_name_by_idx(g.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(), name.size(), H5P_DEFAULT) < 0)
        return damaged(path, "a link name cannot be read");
      name.resize(static_cast<std::size_t>(len));
      names.push_back(std::move(name));
    }
    std::sort(names.begin(), names.end(), std::greater<>());  // popped in ascending order
    std::vector<std::pair<std::string, int>> groups;
    std::vector<ObjectEntry> here;
    for (const auto& name : names) {
      const std::string child = path == "/" ? "/" + name : path + "/" + name;
      H5L_info_t li;
      if (H5Lget_info(g.get(), name.c_str(), &li, H5P_DEFAULT) < 0) return damaged(child, "link cannot be read");
      if (li.type != H5L_TYPE_HARD) return damaged(child, "is a soft or external link, which an archive must not hold");
      H5O_info_t oi;
      if (H5Oget_info_by_name2(g.get(), name.c_str(), &oi, H5O_INFO_BASIC, H5P_DEFAULT) < 0)
        return damaged(child, "object cannot be read");
      if (!seen.insert(oi.addr).second) return damaged(child, "is linked more than once");
      if (out.size() + here.size() >= kMaxObjects) return damaged(path, "implausibly many objects");
      if (oi.type == H5O_TYPE_GROUP) {
        if (depth + 1 > kMaxDepth) return damaged(child, "is nested too deeply");
        groups.emplace_back(child, depth + 1);
        here.push_back({child, true});
      } else if (oi.type == H5O_TYPE_DATASET) {
        here.push_back({child, false});
      } else {
        return damaged(child, "is neither a group nor a dataset");
      }
    }
    out.insert(out.end(), here.begin(), here.end());
    for (auto& gr : groups) stack.push_back(gr);
  }
  // spec §8.1: the digest table's order, paths sorted bytewise ("/" first).
  std::sort(out.begin(), out.end(), [](const ObjectEntry& a, const ObjectEntry& b) { return a.path < b.path; });
  return out;
}

Result<Digest> object_digest(hid_t file, const ObjectEntry& obj, std::uint64_t file_bytes) {
  h5::Handle o(H5Oopen(file, obj.path.c_str(), H5P_DEFAULT));
  if (!o.valid()) return damaged(obj.path, "cannot be opened");
  Hasher h;
  static const char tag[] = "mocarc-fixity-1";
  h.bytes(tag, sizeof tag);  // including its NUL
  h.text(obj.path);
  h.u8(obj.is_group ? 'G' : 'D');
  auto names = sorted_attr_names(o.get(), obj.path);
  if (!names) return names.error();
  h.u64(names->size());
  for (const auto& n : *names) MOCARC_TRY(hash_attr(o.get(), obj.path, n, h));
  if (obj.is_group) {
    H5G_info_t gi;
    if (H5Gget_info(o.get(), &gi) < 0 || gi.nlinks > kMaxObjects) return damaged(obj.path, "links cannot be listed");
    std::vector<std::string> links;
    for (hsize_t i = 0; i < gi.nlinks; ++i) {
      const ssize_t len = H5Lget_name_by_idx(o.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
      if (len <= 0 || len > 65535) return damaged(obj.path, "a link name cannot be read");
      std::string name(static_cast<std::size_t>(len) + 1, '\0');
      H5Lget_name_by_idx(o.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(), name.size(), H5P_DEFAULT);
      name.resize(static_cast<std::size_t>(len));
      links.push_back(std::move(name));
    }
    std::sort(links.begin(), links.end());
    h.u64(links.size());
    for (const auto& l : links) h.text(l);
  } else {
    MOCARC_TRY(hash_dataset_data(o.get(), obj.path, file_bytes, h));
  }
  return h.digest();
}

Status write_digests(hid_t file, std::uint64_t file_bytes) {
  auto objects = walk(file);
  if (!objects) return output_error(objects.error().message);
  std::vector<std::uint8_t> table;
  for (const auto& obj : *objects) {
    auto digest = object_digest(file, obj, file_bytes);
    if (!digest) return output_error(digest.error().message);
    table.insert(table.end(), digest->begin(), digest->end());
  }
  if (objects->size() > kMaxTableRows) return output_error("too many objects for the fixity table");
  h5::Handle root(H5Gopen2(file, "/", H5P_DEFAULT));
  if (H5Aexists(root.get(), kAttr) > 0) H5Adelete(root.get(), kAttr);
  const hsize_t dims[2] = {objects->size(), kDigestBytes};
  h5::Handle space(H5Screate_simple(2, dims, nullptr));
  h5::Handle a(H5Acreate2(root.get(), kAttr, H5T_STD_U8LE, space.get(), H5P_DEFAULT, H5P_DEFAULT));
  if (!a.valid() || H5Awrite(a.get(), H5T_NATIVE_UINT8, table.data()) < 0)
    return output_error(std::string("cannot write the fixity digests: ") + h5::error_stack_text());
  return {};
}

namespace {
// The stored table of spec §8.1: rows of 32 bytes, or an error saying why it cannot be used.
Result<std::vector<Digest>> read_table(hid_t file) {
  h5::Handle root(H5Gopen2(file, "/", H5P_DEFAULT));
  if (!root.valid() || H5Aexists(root.get(), kAttr) <= 0) return damaged("/", std::string(kAttr) + " is missing");
  h5::Handle a(H5Aopen(root.get(), kAttr, H5P_DEFAULT));
  h5::Handle ft(H5Aget_type(a.get()));
  h5::Handle sp(H5Aget_space(a.get()));
  hsize_t dims[2] = {0, 0};
  if (!a.valid() || H5Tget_class(ft.get()) != H5T_INTEGER || H5Tget_size(ft.get()) != 1 ||
      H5Sget_simple_extent_ndims(sp.get()) != 2 || H5Sget_simple_extent_dims(sp.get(), dims, nullptr) != 2 ||
      dims[1] != kDigestBytes || dims[0] > kMaxTableRows)
    return damaged("/", std::string(kAttr) + " is not a table of " + std::to_string(kDigestBytes) + "-byte digests");
  std::vector<Digest> rows(static_cast<std::size_t>(dims[0]));
  if (!rows.empty() && H5Aread(a.get(), H5T_NATIVE_UINT8, rows.data()) < 0)
    return damaged("/", std::string(kAttr) + " cannot be read");
  return rows;
}
}  // namespace

std::vector<IntegrityCheck> check_digests(hid_t file, std::uint64_t file_bytes) {
  std::vector<IntegrityCheck> out;
  auto objects = walk(file);
  if (!objects) {
    out.push_back({"/", "structure", false, objects.error().message});
    return out;
  }
  auto table = read_table(file);
  if (!table) {
    out.push_back({"/", kAttr, false, table.error().message});
    return out;
  }
  // Rows and objects correspond by position only when no object was added or removed; if one was, its
  // parent group's digest (which covers the link names) fails, and the count is reported at "/".
  const bool same_count = table->size() == objects->size();
  for (std::size_t i = 0; i < objects->size(); ++i) {
    const ObjectEntry& obj = (*objects)[i];
    if (!same_count && i > 0) break;
    IntegrityCheck c{obj.path, kAttr, true, ""};
    auto digest = object_digest(file, obj, file_bytes);
    if (!digest) {
      c.ok = false;
      c.message = digest.error().message;
    } else if (!same_count) {
      c.ok = false;
      c.message = "/: digest mismatch: the archive holds " + std::to_string(objects->size()) +
                  " groups and datasets, its digests cover " + std::to_string(table->size()) +
                  " (an object was added or removed)";
    } else if ((*table)[i] != *digest) {
      c.ok = false;
      c.message = obj.path + ": digest mismatch";
    }
    out.push_back(std::move(c));
  }
  return out;
}

double sum_weight(std::uint64_t k) { return decoded_sum_weight(k); }

std::vector<double> decoded_sums(const std::vector<double>& decoded, std::size_t n_frames, std::size_t n_channels,
                                 const std::vector<std::uint8_t>& valid) {
  const std::size_t nm = n_channels / 3;
  std::vector<double> out(nm, 0.0);
  for (std::size_t m = 0; m < nm; ++m) {
    double s = 0;
    for (std::size_t f = 0; f < n_frames; ++f) {
      if (!valid[f * nm + m]) continue;
      for (std::size_t a = 0; a < 3; ++a) s += sum_weight(3 * static_cast<std::uint64_t>(f) + a) * decoded[(3 * m + a) * n_frames + f];
    }
    out[m] = s;
  }
  return out;
}

bool sums_agree(double stored_sum, double sum, double weighted_abs) {
  for (double v : {stored_sum, sum, weighted_abs})
    if (!std::isfinite(v)) return false;
  return std::fabs(stored_sum - sum) <= kSumTolerance * weighted_abs;
}

}  // namespace mocarc::fixity
