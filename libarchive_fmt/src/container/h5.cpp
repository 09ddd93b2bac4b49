#include "container/h5.hpp"

#include <algorithm>

#include <cstring>
#include <mutex>

namespace mocarc::h5 {

void Handle::reset() {
  if (id_ < 0) return;
  switch (H5Iget_type(id_)) {
    case H5I_FILE: H5Fclose(id_); break;
    case H5I_GROUP: H5Gclose(id_); break;
    case H5I_DATASET: H5Dclose(id_); break;
    case H5I_DATASPACE: H5Sclose(id_); break;
    case H5I_DATATYPE: H5Tclose(id_); break;
    case H5I_ATTR: H5Aclose(id_); break;
    case H5I_GENPROP_LST: H5Pclose(id_); break;
    default: break;
  }
  id_ = H5I_INVALID_HID;
}

void silence_errors() {
  static std::once_flag once;
  std::call_once(once, [] { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); });
}

hid_t transfer_plist() {
  static const hid_t plist = [] {
    const hid_t p = H5Pcreate(H5P_DATASET_XFER);
    if (p >= 0) H5Pset_buffer(p, 64 << 10, nullptr, nullptr);
    return p >= 0 ? p : H5P_DEFAULT;
  }();
  return plist;
}

std::string error_stack_text() {
  std::string text;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned n, const H5E_error2_t* e, void* data) -> herr_t {
        auto* t = static_cast<std::string*>(data);
        if (n < 2 && e->desc && *e->desc) {  // the innermost two say what actually failed
          if (!t->empty()) *t += "; ";
          *t += e->desc;
        }
        return 0;
      },
      &text);
  H5Eclear2(H5E_DEFAULT);
  return text.empty() ? "HDF5 error" : text;
}

namespace {
// Variable-length UTF-8, used only as a memory type when reading variable-length strings written by others.
Handle utf8_string_type() {
  Handle t(H5Tcopy(H5T_C_S1));
  H5Tset_size(t.get(), H5T_VARIABLE);
  H5Tset_cset(t.get(), H5T_CSET_UTF8);
  return t;
}
Status write_attr(hid_t obj, const char* name, hid_t type, const void* value) {
  Handle space(H5Screate(H5S_SCALAR));
  if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
  Handle a(H5Acreate2(obj, name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT));
  if (!a.valid() || H5Awrite(a.get(), type, value) < 0)
    return output_error(std::string("cannot write attribute ") + name + ": " + error_stack_text());
  return {};
}
}  // namespace

// spec §1: text is stored as fixed-length, null-terminated UTF-8 strings (size = bytes + 1). Fixed-length
// strings live inside their object; variable-length ones would each need a 4 KiB global-heap collection.
Handle fixed_utf8_type(std::size_t bytes) {
  Handle t(H5Tcopy(H5T_C_S1));
  H5Tset_size(t.get(), bytes + 1);
  H5Tset_strpad(t.get(), H5T_STR_NULLTERM);
  H5Tset_cset(t.get(), H5T_CSET_UTF8);
  return t;
}

Handle object_create_plist(hid_t cls) {
  Handle p(H5Pcreate(cls));
  if (cls == H5P_DATASET_CREATE) {
    H5Pset_fill_time(p.get(), H5D_FILL_TIME_NEVER);  // every byte is written anyway
#if H5_VERSION_GE(1, 10, 5)
    // A minimal object header: HDF5 otherwise reserves 256 bytes per dataset for attributes that may come;
    // the few attributes mocarc adds go to a small continuation block (spec §3.1). Only the writer's
    // allocation changes, not the object formats: every HDF5 1.8 library reads the result.
    H5Pset_dset_no_attrs_hint(p.get(), true);
#endif
  }
  // No access/modification times: identical inputs give identical files (apart from /created), and
  // each object header is 32 bytes smaller.
  H5Pset_obj_track_times(p.get(), false);
  return p;
}

Status write_string_attr(hid_t obj, const char* name, const std::string& value) {
  Handle t = fixed_utf8_type(value.size());
  return write_attr(obj, name, t.get(), value.c_str());
}
Status write_double_attr(hid_t obj, const char* name, double value) {
  return write_attr(obj, name, H5T_NATIVE_DOUBLE, &value);
}
Status write_int_attr(hid_t obj, const char* name, std::int64_t value) {
  return write_attr(obj, name, H5T_NATIVE_INT64, &value);
}
Status write_uint_attr(hid_t obj, const char* name, std::uint64_t value) {
  return write_attr(obj, name, H5T_NATIVE_UINT64, &value);
}

Status write_string_array_attr(hid_t obj, const char* name, const std::vector<std::string>& values) {
  std::size_t width = 0;
  for (const auto& v : values) width = std::max(width, v.size());
  Handle t = fixed_utf8_type(width);
  std::vector<char> buf(values.size() * (width + 1), '\0');
  for (std::size_t i = 0; i < values.size(); ++i) std::memcpy(buf.data() + i * (width + 1), values[i].data(), values[i].size());
  const hsize_t n = values.size();
  Handle space(H5Screate_simple(1, &n, nullptr));
  if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
  Handle a(H5Acreate2(obj, name, t.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT));
  if (!a.valid() || (n > 0 && H5Awrite(a.get(), t.get(), buf.data()) < 0))
    return output_error(std::string("cannot write attribute ") + name + ": " + error_stack_text());
  return {};
}

Status write_uint_array_attr(hid_t obj, const char* name, hid_t file_type, const std::vector<hsize_t>& dims,
                             hid_t mem_type, const void* data) {
  Handle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr));
  if (H5Aexists(obj, name) > 0) H5Adelete(obj, name);
  Handle a(H5Acreate2(obj, name, file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT));
  if (!a.valid() || H5Awrite(a.get(), mem_type, data) < 0)
    return output_error(std::string("cannot write attribute ") + name + ": " + error_stack_text());
  return {};
}

Result<Handle> create_group(hid_t parent, const char* name) {
  Handle gcpl = object_create_plist(H5P_GROUP_CREATE);
  Handle g(H5Gcreate2(parent, name, H5P_DEFAULT, gcpl.get(), H5P_DEFAULT));
  if (!g.valid()) return output_error(std::string("cannot create group ") + name + ": " + error_stack_text());
  return g;
}

Status write_string_dataset(hid_t parent, const char* name, const std::vector<std::string>& values, hsize_t cols) {
  std::size_t width = 0;
  for (const auto& v : values) width = std::max(width, v.size());
  Handle t = fixed_utf8_type(width);
  const hsize_t rows = cols ? values.size() / cols : 0;
  hsize_t dims[2] = {rows, cols};
  Handle space(H5Screate_simple(cols == 1 ? 1 : 2, dims, nullptr));
  std::vector<char> buf(values.size() * (width + 1), '\0');
  for (std::size_t i = 0; i < values.size(); ++i) std::memcpy(buf.data() + i * (width + 1), values[i].data(), values[i].size());
  Handle dcpl = object_create_plist(H5P_DATASET_CREATE);
  if (!buf.empty() && buf.size() < 32768) H5Pset_layout(dcpl.get(), H5D_COMPACT);
  Handle d(H5Dcreate2(parent, name, t.get(), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT));
  if (!d.valid() || (!buf.empty() && H5Dwrite(d.get(), t.get(), H5S_ALL, H5S_ALL, transfer_plist(), buf.data()) < 0))
    return output_error(std::string("cannot write dataset ") + name + ": " + error_stack_text());
  return {};
}

namespace {
hsize_t rows_per_chunk(const std::vector<hsize_t>& dims, std::size_t elem_bytes) {
  hsize_t row_elems = 1;
  for (std::size_t i = 1; i < dims.size(); ++i) row_elems *= dims[i];
  // At most 64 KiB a chunk, and all chunks nearly equal: HDF5 allocates the last chunk whole, so chunks of
  // exactly 64 KiB would leave up to 64 KiB unused at the end of a large attachment (spec §3.1).
  const hsize_t max_rows = std::max<hsize_t>(1, std::min<hsize_t>(dims[0], (1u << 16) / std::max<hsize_t>(1, row_elems * elem_bytes)));
  const hsize_t n_chunks = (dims[0] + max_rows - 1) / max_rows;
  return std::max<hsize_t>(1, (dims[0] + n_chunks - 1) / n_chunks);
}
}  // namespace

hsize_t numeric_chunks(const std::vector<hsize_t>& dims, std::size_t elem_bytes) {
  hsize_t n = 1;
  for (hsize_t x : dims) n *= x;
  if (dims.empty() || n == 0 || n * elem_bytes <= 4096) return 0;
  const hsize_t r = rows_per_chunk(dims, elem_bytes);
  return (dims[0] + r - 1) / r;
}

Status write_numeric_dataset(hid_t parent, const char* name, hid_t type, const std::vector<hsize_t>& dims,
                             const void* data, std::size_t elem_bytes) {
  hsize_t n = 1;
  for (hsize_t x : dims) n *= x;
  Handle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr));
  Handle dcpl = object_create_plist(H5P_DATASET_CREATE);
  // spec §3.4: payload-sized data is chunked with Fletcher32 (HDF5 verifies it on every read); small tables
  // are compact (stored in the object header, no extra allocation) and covered by the content digest.
  if (numeric_chunks(dims, elem_bytes) > 0) {
    std::vector<hsize_t> chunk = dims;
    chunk[0] = rows_per_chunk(dims, elem_bytes);
    H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data());
    H5Pset_fletcher32(dcpl.get());
  } else if (n > 0) {
    H5Pset_layout(dcpl.get(), H5D_COMPACT);
  }
  Handle d(H5Dcreate2(parent, name, type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT));
  if (!d.valid() || (n > 0 && H5Dwrite(d.get(), type, H5S_ALL, H5S_ALL, transfer_plist(), data) < 0))
    return output_error(std::string("cannot write dataset ") + name + ": " + error_stack_text());
  return {};
}

bool exists(hid_t loc, const char* path) {
  // H5Lexists on "/a/b" needs "/a" to exist; walk the components.
  std::string p;
  const std::string full(path);
  std::size_t pos = 0;
  while (pos < full.size()) {
    std::size_t next = full.find('/', pos + 1);
    if (next == std::string::npos) next = full.size();
    p = full.substr(0, next);
    if (p != "/" && H5Lexists(loc, p.c_str(), H5P_DEFAULT) <= 0) return false;
    pos = next;
  }
  return true;
}

Result<std::string> read_string_attr(hid_t obj, const char* name) {
  if (H5Aexists(obj, name) <= 0) return input_error(std::string("attribute '") + name + "' is missing");
  Handle a(H5Aopen(obj, name, H5P_DEFAULT));
  Handle ft(H5Aget_type(a.get()));
  Handle space(H5Aget_space(a.get()));
  if (H5Tget_class(ft.get()) != H5T_STRING || H5Sget_simple_extent_npoints(space.get()) != 1)
    return input_error(std::string("attribute '") + name + "' is not a text value");
  if (H5Tis_variable_str(ft.get()) > 0) {
    Handle mt = utf8_string_type();
    H5Tset_cset(mt.get(), H5Tget_cset(ft.get()));  // HDF5 does not convert between ASCII and UTF-8
    char* p = nullptr;
    if (H5Aread(a.get(), mt.get(), &p) < 0) return input_error(std::string("attribute '") + name + "' cannot be read");
    std::string s = p ? p : "";
    if (p) H5free_memory(p);
    return s;
  }
  const std::size_t size = H5Tget_size(ft.get());
  if (size > (1u << 24)) return input_error(std::string("attribute '") + name + "' is implausibly long");
  std::string s(size, '\0');
  Handle mt(H5Tcopy(ft.get()));
  if (size > 0 && H5Aread(a.get(), mt.get(), s.data()) < 0)
    return input_error(std::string("attribute '") + name + "' cannot be read");
  s.resize(std::strlen(s.c_str()));
  return s;
}

namespace {
template <class T>
Result<T> read_scalar_attr(hid_t obj, const char* name, hid_t mem_type, H5T_class_t cls, const char* what) {
  if (H5Aexists(obj, name) <= 0) return input_error(std::string("attribute '") + name + "' is missing");
  Handle a(H5Aopen(obj, name, H5P_DEFAULT));
  Handle ft(H5Aget_type(a.get()));
  Handle space(H5Aget_space(a.get()));
  const H5T_class_t c = H5Tget_class(ft.get());
  const bool numeric_ok = (c == cls) || (cls == H5T_FLOAT && c == H5T_INTEGER);
  if (!numeric_ok || H5Sget_simple_extent_npoints(space.get()) != 1)
    return input_error(std::string("attribute '") + name + "' is not " + what);
  T v{};
  if (H5Aread(a.get(), mem_type, &v) < 0) return input_error(std::string("attribute '") + name + "' cannot be read");
  return v;
}
}  // namespace

Result<double> read_double_attr(hid_t obj, const char* name) {
  return read_scalar_attr<double>(obj, name, H5T_NATIVE_DOUBLE, H5T_FLOAT, "a number");
}
Result<std::int64_t> read_int_attr(hid_t obj, const char* name) {
  return read_scalar_attr<std::int64_t>(obj, name, H5T_NATIVE_INT64, H5T_INTEGER, "an integer");
}

Result<std::vector<std::pair<std::string, AttrValue>>> read_all_attrs(hid_t obj, const char* skip) {
  H5O_info_t info;
  if (H5Oget_info2(obj, &info, H5O_INFO_NUM_ATTRS) < 0) return input_error("cannot list attributes");
  if (info.num_attrs > 100000) return input_error("implausibly many attributes");
  std::vector<std::pair<std::string, AttrValue>> out;
  for (hsize_t i = 0; i < info.num_attrs; ++i) {
    char name[1024];
    if (H5Aget_name_by_idx(obj, ".", H5_INDEX_CRT_ORDER, H5_ITER_INC, i, name, sizeof name, H5P_DEFAULT) < 0 &&
        H5Aget_name_by_idx(obj, ".", H5_INDEX_NAME, H5_ITER_INC, i, name, sizeof name, H5P_DEFAULT) < 0)
      return input_error("cannot read an attribute name");
    if (skip && std::strcmp(name, skip) == 0) continue;
    Handle a(H5Aopen(obj, name, H5P_DEFAULT));
    Handle ft(H5Aget_type(a.get()));
    AttrValue v;
    switch (H5Tget_class(ft.get())) {
      case H5T_STRING: {
        auto s = read_string_attr(obj, name);
        if (!s) return s.error();
        v.kind = AttrValue::Kind::string;
        v.s = *s;
        break;
      }
      case H5T_INTEGER: {
        auto x = read_int_attr(obj, name);
        if (!x) return x.error();
        v.kind = AttrValue::Kind::integer;
        v.i = *x;
        break;
      }
      case H5T_FLOAT: {
        auto x = read_double_attr(obj, name);
        if (!x) return x.error();
        v.kind = AttrValue::Kind::real;
        v.d = *x;
        break;
      }
      default: return input_error(std::string("attribute '") + name + "' has an unsupported type");
    }
    out.emplace_back(name, std::move(v));
  }
  return out;
}

std::uint64_t chunk_bytes(hid_t dset) {
  Handle dcpl(H5Dget_create_plist(dset));
  if (!dcpl.valid() || H5Pget_layout(dcpl.get()) != H5D_CHUNKED) return 0;
  hsize_t dims[H5S_MAX_RANK];
  const int rank = H5Pget_chunk(dcpl.get(), H5S_MAX_RANK, dims);
  if (rank <= 0) return 0;
  Handle t(H5Dget_type(dset));
  std::uint64_t bytes = t.valid() ? std::max<std::uint64_t>(1, H5Tget_size(t.get())) : 1;
  for (int k = 0; k < rank; ++k) {
    if (dims[k] != 0 && bytes > UINT64_MAX / dims[k]) return UINT64_MAX;
    bytes *= dims[k];
  }
  return bytes;
}

bool chunks_plausible(hid_t dset, std::uint64_t file_bytes, std::uint64_t max_chunk_bytes) {
  const std::uint64_t whole = chunk_bytes(dset);
  if (whole == 0) return true;
  if (whole > max_chunk_bytes) return false;
  Handle space(H5Dget_space(dset));
  hsize_t n = 0;
  if (!space.valid() || H5Dget_num_chunks(dset, space.get(), &n) < 0) return false;
  hsize_t offset[H5S_MAX_RANK];
  for (hsize_t i = 0; i < n; ++i) {
    unsigned mask = 0;
    haddr_t addr = 0;
    hsize_t size = 0;
    if (H5Dget_chunk_info(dset, space.get(), i, offset, &mask, &addr, &size) < 0) return false;
    if (size > max_chunk_bytes || addr == HADDR_UNDEF || addr > file_bytes || size > file_bytes - addr) return false;
  }
  return true;
}

bool chunks_plausible(hid_t dset) {
  if (chunk_bytes(dset) == 0) return true;
  Handle file(H5Iget_file_id(dset));
  hsize_t size = 0;
  if (!file.valid() || H5Fget_filesize(file.get(), &size) < 0) return false;
  return chunks_plausible(dset, size, 2 * std::uint64_t{size} + (1u << 20));
}

Result<std::vector<hsize_t>> dataset_dims(hid_t dset) {
  Handle space(H5Dget_space(dset));
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0 || rank > 4) return input_error("dataset has an unsupported shape");
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  return dims;
}

Result<std::vector<std::string>> read_string_array_attr(hid_t obj, const char* name, std::uint64_t max_elems) {
  if (H5Aexists(obj, name) <= 0) return input_error(std::string("attribute '") + name + "' is missing");
  Handle a(H5Aopen(obj, name, H5P_DEFAULT));
  Handle ft(H5Aget_type(a.get()));
  Handle space(H5Aget_space(a.get()));
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (!a.valid() || H5Tget_class(ft.get()) != H5T_STRING || H5Sget_simple_extent_ndims(space.get()) != 1 || n < 0 ||
      static_cast<std::uint64_t>(n) > max_elems)
    return input_error(std::string("attribute '") + name + "' is not a list of texts");
  std::vector<std::string> out;
  if (H5Tis_variable_str(ft.get()) > 0) {
    Handle mt = utf8_string_type();
    H5Tset_cset(mt.get(), H5Tget_cset(ft.get()));
    std::vector<char*> ptrs(static_cast<std::size_t>(n), nullptr);
    if (n > 0 && H5Aread(a.get(), mt.get(), ptrs.data()) < 0)
      return input_error(std::string("attribute '") + name + "' cannot be read");
    for (char* p : ptrs) {
      out.emplace_back(p ? p : "");
      if (p) H5free_memory(p);
    }
    return out;
  }
  const std::size_t width = H5Tget_size(ft.get());
  if (width == 0 || width > (1u << 16)) return input_error(std::string("attribute '") + name + "' is implausibly wide");
  std::vector<char> buf(static_cast<std::size_t>(n) * width + 1, '\0');
  Handle mt(H5Tcopy(ft.get()));
  if (n > 0 && H5Aread(a.get(), mt.get(), buf.data()) < 0)
    return input_error(std::string("attribute '") + name + "' cannot be read");
  for (hssize_t i = 0; i < n; ++i) {
    const char* p = buf.data() + static_cast<std::size_t>(i) * width;
    out.emplace_back(p, strnlen(p, width));
  }
  return out;
}

Result<std::vector<std::uint64_t>> read_uint_array_attr(hid_t obj, const char* name, std::uint64_t max_elems,
                                                        std::vector<hsize_t>* dims) {
  if (H5Aexists(obj, name) <= 0) return input_error(std::string("attribute '") + name + "' is missing");
  Handle a(H5Aopen(obj, name, H5P_DEFAULT));
  Handle ft(H5Aget_type(a.get()));
  Handle space(H5Aget_space(a.get()));
  const int rank = H5Sget_simple_extent_ndims(space.get());
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (!a.valid() || H5Tget_class(ft.get()) != H5T_INTEGER || rank < 1 || rank > 2 || n < 0 ||
      static_cast<std::uint64_t>(n) > max_elems)
    return input_error(std::string("attribute '") + name + "' is not an array of integers");
  dims->assign(static_cast<std::size_t>(rank), 0);
  H5Sget_simple_extent_dims(space.get(), dims->data(), nullptr);
  std::vector<std::uint64_t> out(static_cast<std::size_t>(n));
  if (n > 0 && H5Aread(a.get(), H5T_NATIVE_UINT64, out.data()) < 0)
    return input_error(std::string("attribute '") + name + "' cannot be read");
  return out;
}

Result<std::vector<std::string>> read_string_dataset(hid_t parent, const char* name, hsize_t* cols) {
  Handle d(H5Dopen2(parent, name, H5P_DEFAULT));
  if (!d.valid()) return input_error(std::string("dataset ") + name + " is missing");
  if (!chunks_plausible(d.get())) return input_error(std::string("dataset ") + name + " has a chunk larger than, or outside, the file");
  auto dims = dataset_dims(d.get());
  if (!dims) return dims.error();
  if (dims->empty() || dims->size() > 2) return input_error(std::string("dataset ") + name + " has the wrong shape");
  std::uint64_t n = (*dims)[0] * (dims->size() == 2 ? (*dims)[1] : 1);
  if (n > (1u << 24)) return input_error(std::string("dataset ") + name + " is implausibly large");
  if (cols) *cols = dims->size() == 2 ? (*dims)[1] : 1;
  Handle ft(H5Dget_type(d.get()));
  if (H5Tget_class(ft.get()) != H5T_STRING) return input_error(std::string("dataset ") + name + " is not a text array");
  std::vector<std::string> out;
  out.reserve(static_cast<std::size_t>(n));
  if (H5Tis_variable_str(ft.get()) > 0) {
    Handle mt = utf8_string_type();
    H5Tset_cset(mt.get(), H5Tget_cset(ft.get()));
    std::vector<char*> ptrs(static_cast<std::size_t>(n), nullptr);
    if (n > 0 && H5Dread(d.get(), mt.get(), H5S_ALL, H5S_ALL, transfer_plist(), ptrs.data()) < 0)
      return verification_error(std::string("dataset ") + name + " cannot be read: " + error_stack_text());
    for (char* p : ptrs) {
      out.emplace_back(p ? p : "");
      if (p) H5free_memory(p);
    }
    return out;
  }
  const std::size_t width = H5Tget_size(ft.get());
  if (width == 0 || width > (1u << 20) || n * width > (1ull << 30))
    return input_error(std::string("dataset ") + name + " is implausibly large");
  std::vector<char> buf(static_cast<std::size_t>(n) * width + 1, '\0');
  if (n > 0 && H5Dread(d.get(), ft.get(), H5S_ALL, H5S_ALL, transfer_plist(), buf.data()) < 0)
    return verification_error(std::string("dataset ") + name + " cannot be read: " + error_stack_text());
  for (std::size_t i = 0; i < n; ++i) {
    const char* p = buf.data() + i * width;
    out.emplace_back(p, strnlen(p, width));
  }
  return out;
}

}  // namespace mocarc::h5
