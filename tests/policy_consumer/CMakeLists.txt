# A robot's program in miniature, built out of tree against an installed activesense package
# (tests/policy/install_test.cpp configures it with -DCMAKE_PREFIX_PATH=<install prefix>). It sees
# only what find_package(activesense) gives: activesense::policy, with nlohmann-json and
# OpenSSL's libcrypto.
cmake_minimum_required(VERSION 3.25)
project(activesense_policy_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(activesense 0.1 REQUIRED)
add_executable(policy_consumer main.cpp)
target_link_libraries(policy_consumer PRIVATE activesense::policy)
