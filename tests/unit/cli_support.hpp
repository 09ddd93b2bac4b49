// cli_support.hpp: running the mocarc binary from tests and capturing what it says.
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "test_support.hpp"

namespace mocarc::test {

struct RunResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Runs `mocarc <args>` (args are passed to the shell as written; quote paths yourself).
inline RunResult run_mocarc(const std::string& args) {
  static int n = 0;
  const std::string base = std::filesystem::temp_directory_path() / ("mocarc-cli-" + std::to_string(::getpid()) + "-" + std::to_string(n++));
  const std::string cmd = std::string(MOCARC_TOOL) + " " + args + " >" + base + ".out 2>" + base + ".err";
  const int status = std::system(cmd.c_str());
  RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(base + ".out");
  r.err = slurp(base + ".err");
  std::filesystem::remove(base + ".out");
  std::filesystem::remove(base + ".err");
  return r;
}

inline std::string q(const std::string& s) { return "'" + s + "'"; }

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// Files in a folder (to check that a failed command left nothing behind).
inline int count_files(const std::filesystem::path& dir) {
  int n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++n;
  return n;
}

inline std::string sample(const std::string& name) { return std::string(MOCARC_SOURCE_DIR) + "/samples/" + name; }

}  // namespace mocarc::test
