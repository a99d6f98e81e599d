# silo::live: the browser view of a recording or of results files (docs/live-view.md).
# The page is one HTML file with its script and style; it is embedded as a byte array (nothing is
# fetched at run time), regenerated when the file changes.
set(page ${CMAKE_CURRENT_SOURCE_DIR}/src/page/index.html)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${page})
file(READ ${page} page_hex HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," page_bytes "${page_hex}")
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/page_data.cpp CONTENT
"// Generated from live/src/page/index.html by live/CMakeLists.txt.
#include \"detail/page.hpp\"
namespace silo::live::detail {
namespace { constexpr unsigned char bytes[] = {${page_bytes}}; }
std::string_view page_html() { return {reinterpret_cast<const char*>(bytes), sizeof bytes}; }
}
")
silo_add_module(live
  SOURCES
    src/flow_rate.cpp
    src/server.cpp
    ${CMAKE_CURRENT_BINARY_DIR}/page_data.cpp
  PUBLIC_DEPS silo::core silo::acquisition
  PRIVATE_DEPS silo::analysis PkgConfig::HTTPLIB Threads::Threads)
