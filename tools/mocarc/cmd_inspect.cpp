// mocarc inspect: what an archive holds, without decoding the coordinates.
#include <iostream>

#include "cli.hpp"

namespace mocarc::cli {

void add_inspect(CLI::App& app, int& rc) {
  struct Args {
    std::string archive;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* sub = app.add_subcommand("inspect", "Show an archive's format version, metadata, markers, scheme, bound and sizes");
  sub->add_option("ARCHIVE", a->archive, "archive to show")->required();
  sub->add_flag("--json", a->json, "print as JSON");
  sub->callback([a, &rc] {
    auto reader = ArchiveReader::open(a->archive);
    if (!reader) {
      rc = fail(reader.error());
      return;
    }
    if (a->json) std::cout << summary_json(reader->summary()).dump(2) << "\n";
    else std::cout << a->archive << "\n" << summary_text(reader->summary());
    rc = 0;
  });
}

}  // namespace mocarc::cli
