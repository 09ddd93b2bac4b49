// page_assets.hpp: the fixed parts of the report page (style, layout, script), kept apart from the C++ that fills
// in the data so each can be read on its own.
#pragma once

namespace mocarc::report {
extern const char* const kReportCss;
extern const char* const kReportBody;  // the sections the script draws into
extern const char* const kReportJs;
}  // namespace mocarc::report
