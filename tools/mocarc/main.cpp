// mocarc: one binary, subcommands (CLI11). Exit codes are documented in README.md.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>

#include "cli.hpp"
#include "mocarc/timing.hpp"

int main(int argc, char** argv) {
  CLI::App app{"mocarc: archive optical motion-capture recordings under a guaranteed error bound"};
  app.set_version_flag("--version", "mocarc " MOCARC_VERSION);
  app.require_subcommand(1);
  int rc = 0;
  mocarc::cli::add_pack(app, rc);
  mocarc::cli::add_unpack(app, rc);
  mocarc::cli::add_inspect(app, rc);
  mocarc::cli::add_verify(app, rc);
  mocarc::cli::add_report(app, rc);
  mocarc::cli::add_plot(app, rc);
  mocarc::cli::add_study(app, rc);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11 returns 0 for --help/--version; every real parse error is a usage error (exit 2).
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  if (mocarc::timing::enabled()) {
    for (const auto& [phase, seconds] : mocarc::timing::recorded())
      std::fprintf(stderr, "timing %-28s %9.3f ms\n", phase.c_str(), seconds * 1e3);
  }
  return rc;
}
