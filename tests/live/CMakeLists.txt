# The browser view: the live flow rate against the analysis, the feed, the server over HTTP, the CLI's
# refusals, and (where chromium is installed) a real headless browser on `silo acquire --serve`.
silo_add_test(live_tests
  SOURCES live_test.cpp browser_test.cpp
  LIBS silo::live silo::analysis silo::acquisition silo::core PkgConfig::HTTPLIB Threads::Threads
  LABELS live
  TIMEOUT 240)
target_include_directories(live_tests PRIVATE ${PROJECT_SOURCE_DIR}/live/src)
target_compile_definitions(live_tests PRIVATE SILO_LIVE_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
add_dependencies(live_tests silo)
