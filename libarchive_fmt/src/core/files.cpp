#include "mocarc/files.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace mocarc {

namespace fs = std::filesystem;

namespace {
constexpr int kTemporarySlots = 16;
constexpr std::size_t kTemporaryPathMax = 4096;
char g_temporary_paths[kTemporarySlots][kTemporaryPathMax];
// 0: free; 1: being filled or emptied; 2: holds a path. Lock-free, so that the handler may read it.
std::atomic<int> g_temporary_state[kTemporarySlots];
static_assert(std::atomic<int>::is_always_lock_free);
}  // namespace

TemporaryFile::TemporaryFile(const std::string& path) {
  if (path.size() >= kTemporaryPathMax) return;
  for (int i = 0; i < kTemporarySlots; ++i) {
    int expected = 0;
    if (!g_temporary_state[i].compare_exchange_strong(expected, 1)) continue;
    std::memcpy(g_temporary_paths[i], path.c_str(), path.size() + 1);
    g_temporary_state[i].store(2);
    slot_ = i;
    return;
  }
}

TemporaryFile::~TemporaryFile() {
  if (slot_ >= 0) g_temporary_state[slot_].store(0);
}

void remove_temporary_files() noexcept {
  for (int i = 0; i < kTemporarySlots; ++i)
    if (g_temporary_state[i].load() == 2) ::unlink(g_temporary_paths[i]);
}

Result<std::vector<std::uint8_t>> read_file_bytes(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return input_error(path + ": no such file");
  if (fs::is_directory(path, ec)) return input_error(path + ": is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) return input_error(path + ": cannot open for reading: " + std::strerror(errno));
  in.seekg(0, std::ios::end);
  const auto size = in.tellg();
  if (size < 0) return input_error(path + ": cannot determine the file size");
  in.seekg(0, std::ios::beg);
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), size))
    return input_error(path + ": read error");
  return bytes;
}

Result<MappedFile> MappedFile::open(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return input_error(path + ": no such file");
  if (fs::is_directory(path, ec)) return input_error(path + ": is a directory, not a file");
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return input_error(path + ": cannot open for reading: " + std::strerror(errno));
  MappedFile m;
  struct stat st {};
  if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
    // MAP_POPULATE maps every page of the page cache now, in one call, instead of one fault per 64 KiB as
    // they are first read: on this project's VM a page fault costs ~10 us.
    void* p = ::mmap(nullptr, static_cast<std::size_t>(st.st_size), PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
    if (p != MAP_FAILED) {
      m.data_ = static_cast<const std::uint8_t*>(p);
      m.size_ = static_cast<std::size_t>(st.st_size);
    }
  }
  ::close(fd);
  return m;
}

MappedFile::MappedFile(MappedFile&& o) noexcept : data_(o.data_), size_(o.size_) {
  o.data_ = nullptr;
  o.size_ = 0;
}

MappedFile& MappedFile::operator=(MappedFile&& o) noexcept {
  if (this != &o) {
    if (data_) ::munmap(const_cast<std::uint8_t*>(data_), size_);
    data_ = o.data_;
    size_ = o.size_;
    o.data_ = nullptr;
    o.size_ = 0;
  }
  return *this;
}

MappedFile::~MappedFile() {
  if (data_) ::munmap(const_cast<std::uint8_t*>(data_), size_);
  data_ = nullptr;
}

std::string temporary_path_for(const std::string& final_path) {
  static std::atomic<unsigned> counter{0};
  fs::path p(final_path);
  const std::string name = "." + p.filename().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                           std::to_string(counter++);
  return (p.parent_path() / name).string();
}

static bool fsync_path(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0) return false;
  const bool ok = ::fsync(fd) == 0;
  ::close(fd);
  return ok;
}

Status commit_temporary(const std::string& tmp_path, const std::string& final_path, bool sync) {
  if (sync && !fsync_path(tmp_path, false)) {
    const std::string why = std::strerror(errno);
    std::remove(tmp_path.c_str());
    return output_error(final_path + ": cannot flush the temporary file to disk: " + why);
  }
  if (std::rename(tmp_path.c_str(), final_path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmp_path.c_str());
    return output_error(final_path + ": cannot move the finished file into place: " + why);
  }
  if (!sync) return {};
  std::string dir = fs::path(final_path).parent_path().string();
  if (dir.empty()) dir = ".";
  fsync_path(dir, true);  // best effort: some file systems refuse fsync on directories
  return {};
}

Status write_file_atomic(const std::string& final_path, std::span<const std::uint8_t> bytes, bool sync) {
  return write_file_atomic_from(
      final_path,
      [&](const PieceWriter& write) {
        write({reinterpret_cast<const char*>(bytes.data()), bytes.size()});
        return Status{};
      },
      sync);
}

Status write_file_atomic_from(const std::string& final_path, const std::function<Status(const PieceWriter&)>& produce,
                              bool sync) {
  const std::string tmp = temporary_path_for(final_path);
  const TemporaryFile registered(tmp);  // removed by the tools' signal handlers if they are interrupted
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return output_error(final_path + ": cannot create a file in its folder: " + std::strerror(errno));
    // After a failed write the stream stays bad and the later pieces are dropped; the check below reports it.
    Status made =
        produce([&](std::string_view piece) { out.write(piece.data(), static_cast<std::streamsize>(piece.size())); });
    if (made && !out.flush()) made = output_error(final_path + ": write failed (disk full?)");
    if (!made) {
      out.close();
      std::remove(tmp.c_str());
      return made;
    }
  }
  return commit_temporary(tmp, final_path, sync);
}

}  // namespace mocarc
