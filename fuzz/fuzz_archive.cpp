// libFuzzer target: the archive reader (open, every integrity check, whole and partial decode) on arbitrary
// bytes written to a temporary file (HDF5 reads files, not buffers) (scripts/fuzz.sh).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include "mocarc/archive.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = "/tmp/mocarc-fuzz-archive-" + std::to_string(::getpid()) + ".mocarc";
  if (std::FILE* f = std::fopen(path.c_str(), "wb")) {
    std::fwrite(data, 1, size, f);
    std::fclose(f);
  } else {
    return 0;
  }
  auto r = mocarc::ArchiveReader::open(path);
  if (r) {
    (void)r->check_all();
    (void)r->decode();
    mocarc::DecodeSelection sel;
    sel.markers = {0};
    sel.frame_begin = r->summary().n_frames / 2;
    (void)r->decode(sel);
  } else {
    (void)mocarc::ArchiveReader::check_file_digests(path);
  }
  return 0;
}
