// cli.hpp: shared pieces of the mocarc subcommands: exit codes, output checks, bounds, JSON.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "mocarc/archive.hpp"
#include "mocarc/error.hpp"
#include "mocarc/pipeline.hpp"
#include "mocarc/report.hpp"

namespace mocarc::cli {

using Json = nlohmann::ordered_json;

// Exit codes (README "Exit codes"): the ErrorKind values.
inline constexpr int kExitOk = 0;
int exit_code(const Error& e);
// Prints "mocarc: <message>" to stderr and returns the exit code for it.
int fail(const Error& e);

// Refuses an existing output unless force; checks that its folder exists. ErrorKind::output.
Status check_output_path(const std::string& path, bool force);

// "0.5", "0.5mm", "1cm", "0.001m" -> millimetres. ErrorKind::usage on anything else.
Result<double> parse_length_mm(const std::string& text);

// Marker indices for a comma-separated list of names (exact match). ErrorKind::usage naming unknown ones.
Result<std::vector<std::size_t>> parse_marker_list(const std::string& list, const std::vector<std::string>& names);

// For options that count (frames, a window, an overlap): the text must be a whole number >= 0. CLI11 reads "-5"
// into a std::size_t as 2^64 - 5; this refuses it first, as a usage error ("--frames: ...").
const CLI::Validator& whole_number();

// The summary of an archive as JSON / as text lines (inspect and pack share them).
Json summary_json(const ArchiveSummary& s);
std::string summary_text(const ArchiveSummary& s);


void add_pack(CLI::App& app, int& rc);
void add_unpack(CLI::App& app, int& rc);
void add_inspect(CLI::App& app, int& rc);
void add_verify(CLI::App& app, int& rc);
void add_report(CLI::App& app, int& rc);
void add_plot(CLI::App& app, int& rc);
void add_study(CLI::App& app, int& rc);

// What report and plot show: the archive decoded, with its summary, and the original if `against` is not empty.
// ErrorKind::input if the original has other markers or another frame count than the archive.
Result<ReportInput> load_report_input(const std::string& archive, const std::string& against);

}  // namespace mocarc::cli
