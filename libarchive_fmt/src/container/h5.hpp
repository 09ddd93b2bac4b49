// h5.hpp (private): a small RAII layer over the HDF5 C API, and error-stack folding.
// Only the container stage includes this (ARCHITECTURE.md).
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "mocarc/error.hpp"

namespace mocarc::h5 {

// Owns one hid_t and closes it with the matching H5*close.
class Handle {
 public:
  Handle() = default;
  explicit Handle(hid_t id) : id_(id) {}
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
    }
    return *this;
  }
  ~Handle() { reset(); }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset();
  // Gives up ownership (the caller closes it, e.g. to see whether H5Fclose failed).
  hid_t release() { return std::exchange(id_, H5I_INVALID_HID); }

 private:
  hid_t id_ = H5I_INVALID_HID;
};

// Turns off HDF5's printing of its error stack (once per process); the library never prints.
void silence_errors();
// The innermost messages of the current HDF5 error stack, e.g. "data error detected by Fletcher32 checksum".
std::string error_stack_text();

// The dataset transfer property list for every H5Dread/H5Dwrite: a 64 KiB type-conversion buffer instead of
// HDF5's 1 MiB one, which it calloc()s on each converting read or write (unpack of choreonet/15: 11 % of the
// time went to zeroing these buffers, one per marker-table column and per index). Created once, never closed.
hid_t transfer_plist();

// ---- writing ----
Handle fixed_utf8_type(std::size_t bytes);
// A creation property list (dataset or group) that does not record object times.
Handle object_create_plist(hid_t cls);
Status write_string_attr(hid_t obj, const char* name, const std::string& value);
Status write_double_attr(hid_t obj, const char* name, double value);
Status write_int_attr(hid_t obj, const char* name, std::int64_t value);
Status write_uint_attr(hid_t obj, const char* name, std::uint64_t value);
// 1-D array attributes (spec §3.4): fixed-length UTF-8 texts as wide as the longest + 1; unsigned integers.
Status write_string_array_attr(hid_t obj, const char* name, const std::vector<std::string>& values);
Status write_uint_array_attr(hid_t obj, const char* name, hid_t file_type, const std::vector<hsize_t>& dims,
                             hid_t mem_type, const void* data);
Result<Handle> create_group(hid_t parent, const char* name);
// 1-D vector of UTF-8 strings (variable length).
Status write_string_dataset(hid_t parent, const char* name, const std::vector<std::string>& values,
                            hsize_t cols = 1);
// How many chunks write_numeric_dataset() gives a dataset of this shape (0: compact, not chunked).
hsize_t numeric_chunks(const std::vector<hsize_t>& dims, std::size_t elem_bytes);
// Numeric dataset with shape dims; `type` a native type. Small ones compact, big ones chunked+fletcher32.
Status write_numeric_dataset(hid_t parent, const char* name, hid_t type, const std::vector<hsize_t>& dims,
                             const void* data, std::size_t elem_bytes);

// ---- reading ----
bool exists(hid_t loc, const char* path);
Result<std::string> read_string_attr(hid_t obj, const char* name);
Result<double> read_double_attr(hid_t obj, const char* name);
Result<std::int64_t> read_int_attr(hid_t obj, const char* name);
// All attributes of an object: name -> value text, doubles and ints kept typed.
struct AttrValue {
  enum class Kind { string, integer, real } kind = Kind::string;
  std::string s;
  std::int64_t i = 0;
  double d = 0;
};
// `skip`: an attribute name to leave out (the fixity digest, which is not part of the values it covers).
Result<std::vector<std::pair<std::string, AttrValue>>> read_all_attrs(hid_t obj, const char* skip = nullptr);
// A 1-D text array attribute (fixed or variable length), at most max_elems values.
Result<std::vector<std::string>> read_string_array_attr(hid_t obj, const char* name, std::uint64_t max_elems);
// An integer array attribute read as uint64 (with its dims), at most max_elems values.
Result<std::vector<std::uint64_t>> read_uint_array_attr(hid_t obj, const char* name, std::uint64_t max_elems,
                                                        std::vector<hsize_t>* dims);
Result<std::vector<std::string>> read_string_dataset(hid_t parent, const char* name, hsize_t* cols = nullptr);
// Dimensions of a dataset (rank <= 2 enforced by callers).
Result<std::vector<hsize_t>> dataset_dims(hid_t dset);
// Bytes of one chunk of a chunked dataset (0 if it is not chunked). HDF5 allocates a whole chunk to read any part
// of it, so a reader checks this against what the file can hold before reading: fuzz_archive found a damaged
// chunk size that made H5Dread allocate 4 GB.
std::uint64_t chunk_bytes(hid_t dset);
// True if every stored chunk of a chunked dataset lies inside the first file_bytes bytes and no chunk, stored or
// whole, is larger than max_chunk_bytes (always true for an unchunked dataset). HDF5 allocates a buffer of the
// stored size a chunk's index gives before it reads it: fuzz_archive found a damaged index entry of 4 GB.
bool chunks_plausible(hid_t dset, std::uint64_t file_bytes, std::uint64_t max_chunk_bytes);
// The same against the dataset's own file: no chunk outside it, none above twice its size plus 1 MiB (mocarc
// compresses nothing through HDF5). Every reader of a dataset calls it before H5Dread.
bool chunks_plausible(hid_t dset);
// Reads a whole numeric dataset as `mem_type` into out (resized to elements * elem_bytes / sizeof(T)).
// Rejects datasets with more than max_elems elements before allocating (a lying file cannot exhaust memory).
template <class T>
Result<std::vector<T>> read_numeric_dataset(hid_t parent, const char* name, hid_t mem_type, std::uint64_t max_elems) {
  Handle d(H5Dopen2(parent, name, H5P_DEFAULT));
  if (!d.valid()) return input_error(std::string("dataset ") + name + " is missing");
  auto dims = dataset_dims(d.get());
  if (!dims) return dims.error();
  std::uint64_t n = 1;
  for (hsize_t x : *dims) {
    if (x != 0 && n > max_elems / x) return input_error(std::string("dataset ") + name + " is implausibly large");
    n *= x;
  }
  if (n > max_elems) return input_error(std::string("dataset ") + name + " is implausibly large");
  Handle ftype(H5Dget_type(d.get()));
  if (H5Tget_class(ftype.get()) != H5Tget_class(mem_type))
    return input_error(std::string("dataset ") + name + " has the wrong element type");
  if (!chunks_plausible(d.get())) return input_error(std::string("dataset ") + name + " has a chunk larger than, or outside, the file");
  std::vector<T> out(static_cast<std::size_t>(n));
  if (n > 0 && H5Dread(d.get(), mem_type, H5S_ALL, H5S_ALL, transfer_plist(), out.data()) < 0)
    return verification_error(std::string("dataset ") + name + " cannot be read: " + error_stack_text());
  return out;
}

}  // namespace mocarc::h5
