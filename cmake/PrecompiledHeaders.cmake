# Precompiled headers, two shared ones: the libraries' and services' (the standard headers and
# nlohmann/json) and the tests' (those plus gtest and Eigen). Each is built once by a carrier
# target and reused by every consumer (REUSE_FROM), since one PCH per target costs more than it
# saves (~16 s of CPU each against 1.5-3 s saved per file; measured under ASan at -O1, see
# scripts/test). Parsing these headers is a third of a test file's compile time at -O1 and more
# at -O0. A consumer whose flags would make GCC reject the PCH fails the build: CMake passes
# -Winvalid-pch, and -Werror makes it an error. httplib is left out: its CPPHTTPLIB_* defines come
# only with PkgConfig::HTTPLIB, and a PCH must see the same defines as the files that use it.
# Off by default, on in scripts/test's sanitizer builds (where the time goes): with the PCH, GCC 12
# at -O3 reports a false -Warray-bounds inside std::string (char_traits.h, from
# services/api/submission.cpp), which -Werror makes a failed release build; the sanitizer builds
# at -O1 compile cleanly with it. Off also checks that every file includes what it uses.
option(ACTIVESENSE_PCH "Use precompiled headers" OFF)

set(activesense_pch_std_headers
    <algorithm> <array> <atomic> <chrono> <cmath> <cstdint> <cstdio> <cstring> <filesystem>
    <fstream> <functional> <iostream> <map> <memory> <mutex> <optional> <set> <sstream> <string>
    <string_view> <thread> <vector> <nlohmann/json.hpp>)

# A carrier: an object library with an empty source whose only product is the PCH.
function(activesense_pch_carrier name)
  cmake_parse_arguments(C "" "" "HEADERS;LIBS;OPTIONS" ${ARGN})
  add_library(${name} OBJECT ${PROJECT_SOURCE_DIR}/cmake/precompiled.cpp)
  target_link_libraries(${name} PRIVATE ${C_LIBS})
  target_compile_options(${name} PRIVATE ${C_OPTIONS})
  target_precompile_headers(${name} PRIVATE ${C_HEADERS})
endfunction()

# Every C++ library and executable defined in `dir` and below reuses `carrier`'s PCH.
function(activesense_reuse_pch dir carrier)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  foreach(t IN LISTS targets)
    get_target_property(type ${t} TYPE)
    if(NOT type MATCHES "^(STATIC_LIBRARY|SHARED_LIBRARY|EXECUTABLE)$")
      continue()
    endif()
    get_target_property(sources ${t} SOURCES)
    if(NOT sources MATCHES "\\.cpp(;|$)")
      continue()  # C only (the generated DDS type descriptors)
    endif()
    target_precompile_headers(${t} REUSE_FROM ${carrier})
  endforeach()
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(d IN LISTS subdirs)
    activesense_reuse_pch(${d} ${carrier})
  endforeach()
endfunction()
