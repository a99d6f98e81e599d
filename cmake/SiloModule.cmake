# silo_add_module(NAME SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# One static library per module, silo_<name>, with the alias silo::<name>. Public headers live in
# <module>/include/silo/<name>/, private ones in <module>/src/ (namespace silo::<name>::detail).
add_library(silo_build_flags INTERFACE)
target_compile_options(silo_build_flags INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                       -Wno-sign-conversion)
if(SILO_WERROR)
  target_compile_options(silo_build_flags INTERFACE -Werror)
endif()
if(SILO_SANITIZERS)
  target_compile_options(silo_build_flags INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                         -fno-sanitize-recover=undefined)
  target_link_options(silo_build_flags INTERFACE -fsanitize=address,undefined)
endif()
option(SILO_TSAN "Build with the thread sanitizer (preset tsan)" OFF)
if(SILO_TSAN)
  target_compile_options(silo_build_flags INTERFACE -fsanitize=thread -fno-omit-frame-pointer)
  target_link_options(silo_build_flags INTERFACE -fsanitize=thread)
endif()
# Fuzzing (preset fuzz, clang): coverage instrumentation plus address and undefined-behaviour
# sanitizers in every module; the fuzz executables add -fsanitize=fuzzer (tests/fuzz/).
option(SILO_FUZZ "Build the libFuzzer targets of tests/fuzz (clang)" OFF)
if(SILO_FUZZ)
  target_compile_options(silo_build_flags INTERFACE -fsanitize=fuzzer-no-link,address,undefined
                         -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(silo_build_flags INTERFACE -fsanitize=address,undefined)
endif()
add_library(silo::build_flags ALIAS silo_build_flags)

function(silo_add_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(silo_${name} STATIC ${ARG_SOURCES})
  add_library(silo::${name} ALIAS silo_${name})
  target_include_directories(silo_${name}
    PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(silo_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS} silo::build_flags)
  set_target_properties(silo_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  set_property(GLOBAL APPEND PROPERTY SILO_MODULES ${name})
endfunction()

# silo_add_test(NAME SOURCES ... LIBS ... [LABELS ...])
# A GoogleTest executable whose tests are registered one by one with ctest.
function(silo_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main silo::build_flags)
  target_compile_definitions(${name} PRIVATE
    SILO_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SILO_IMPORTS_DIR="${PROJECT_SOURCE_DIR}/data_samples/imports"
    SILO_CLI="$<TARGET_FILE:silo>"
    SILO_PYTHON3="${SILO_PYTHON3}")
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 120)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT}
                       DISCOVERY_TIMEOUT 60)
endfunction()
