# activesense: learned sensing strategies (Kwok & Fox 2004) as a distributed experiment service.
cmake_minimum_required(VERSION 3.25)
# C is enabled because idlc-generated type descriptors are C sources (see platform notes).
project(activesense VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(ACTIVESENSE_WERROR "Treat warnings as errors" OFF)
option(ACTIVESENSE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ACTIVESENSE_TSAN "Build with ThreadSanitizer (the services and their tests)" OFF)
option(ACTIVESENSE_BUILD_TESTS "Build the unit and integration tests" ON)
option(ACTIVESENSE_BUILD_BENCH "Build the benchmarks" ON)
# x86-64: the ball filter's kernels four particles at a time too (common/estimation/ball_lanes.hpp).
option(ACTIVESENSE_AVX_LANES "x86-64: the ball filter's AVX kernels too (chosen at run time)" ON)
# libFuzzer targets under tests/fuzz (scripts/fuzz builds them in build/fuzz): clang only.
option(ACTIVESENSE_FUZZ "Build the libFuzzer targets (clang; ASan + UBSan)" OFF)

add_compile_options(-Wall -Wextra)
if(ACTIVESENSE_WERROR)
  add_compile_options(-Werror)
endif()
if(ACTIVESENSE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

if(ACTIVESENSE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "ACTIVESENSE_FUZZ needs clang (libFuzzer): configure with CXX=clang++ CC=clang")
  endif()
  if(ACTIVESENSE_TSAN)
    message(FATAL_ERROR "ACTIVESENSE_FUZZ brings its own sanitizers (ASan + UBSan)")
  endif()
  # Every library carries coverage beside the sanitizers; only the targets link libFuzzer's main.
  # With ACTIVESENSE_SANITIZE (clang) the same build also holds the ASan+UBSan tests: they link
  # without libFuzzer, and the sanitizer runtime answers the coverage callbacks. scripts/test does
  # not use that (the coverage slows the tests' computations 2.6 times: see there).
  add_compile_options(-fsanitize=fuzzer-no-link)
  if(NOT ACTIVESENSE_SANITIZE)
    add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                        -fno-sanitize-recover=undefined)
    add_link_options(-fsanitize=address,undefined)
  endif()
endif()

if(ACTIVESENSE_TSAN)
  if(ACTIVESENSE_SANITIZE)
    message(FATAL_ERROR "ThreadSanitizer cannot be combined with AddressSanitizer")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CycloneDDS REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
# Debian's cpp-httplib is a compiled library; pkg-config carries the defines its ABI was built with.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
if(ACTIVESENSE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
endif()
if(ACTIVESENSE_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

include(cmake/PrecompiledHeaders.cmake)
if(ACTIVESENSE_PCH)
  activesense_pch_carrier(as_pch HEADERS ${activesense_pch_std_headers}
                          LIBS nlohmann_json::nlohmann_json)
endif()

add_subdirectory(proto)
add_subdirectory(common)
add_subdirectory(services)
if(ACTIVESENSE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(ACTIVESENSE_PCH)
  activesense_reuse_pch(common as_pch)
  activesense_reuse_pch(services as_pch)
endif()
if(ACTIVESENSE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(ACTIVESENSE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
