// tests/golden-errors/: files that must be rejected, each with its exit code and message (MANIFEST.tsv),
// run through the CLI. A rejected command leaves no output file.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli_support.hpp"

namespace mocarc {
namespace {

TEST(GoldenErrors, EveryFileIsHandledAsTheManifestSays) {
  const std::string dir = std::string(MOCARC_SOURCE_DIR) + "/tests/golden-errors/";
  std::ifstream manifest(dir + "MANIFEST.tsv");
  ASSERT_TRUE(manifest.good());
  std::string line;
  int rows = 0;
  while (std::getline(manifest, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream in(line);
    std::string file, command, code, fragment;
    std::getline(in, file, '\t');
    std::getline(in, command, '\t');
    std::getline(in, code, '\t');
    std::getline(in, fragment);
    SCOPED_TRACE(file + " " + command);
    test::TempDir tmp;
    std::string args = command + " " + test::q(dir + file);
    std::string out;
    if (command == "pack") out = tmp.file("out.mocarc");
    if (command == "unpack") out = tmp.file("out.csv");
    if (!out.empty()) args += " -o " + test::q(out);
    auto r = test::run_mocarc(args);
    EXPECT_EQ(r.exit_code, std::stoi(code)) << r.out << r.err;
    EXPECT_NE((r.out + r.err).find(fragment), std::string::npos) << "expected '" << fragment << "' in: " << r.out << r.err;
    if (std::stoi(code) != 0) {
      EXPECT_EQ(test::count_files(tmp.path()), 0) << "a rejected command left output";
    }
    if (command == "pack" && std::stoi(code) == 0) {
      auto v = test::run_mocarc("verify " + test::q(out));  // a mangled file that is still readable verifies
      EXPECT_EQ(v.exit_code, 0) << v.out << v.err;
    }
    ++rows;
  }
  EXPECT_GE(rows, 10);
}

}  // namespace
}  // namespace mocarc
