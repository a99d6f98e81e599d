#pragma once
// The page (live/src/page/index.html), embedded at build time by live/CMakeLists.txt.
#include <string_view>

namespace silo::live::detail {
std::string_view page_html();
}
