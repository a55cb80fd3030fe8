# The HTTP client room of the command line (URL, requests, errors) and the tables of the API's
# answers: a library of their own so that tests/cli_api checks them against a real socket.
add_library(as_cli_api api_client.cpp results_tables.cpp)
target_include_directories(as_cli_api PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
find_package(OpenSSL REQUIRED)
target_link_libraries(as_cli_api PUBLIC as_wire nlohmann_json::nlohmann_json
                                 PRIVATE PkgConfig::HTTPLIB OpenSSL::SSL OpenSSL::Crypto)

add_executable(activesense main.cpp simulate.cpp train.cpp lspi_command.cpp evaluate.cpp submit_dds.cpp
                           api_commands.cpp atomic_file.cpp policy_robot.cpp
                           policy_key.cpp)
target_include_directories(activesense PRIVATE ${CMAKE_SOURCE_DIR}/services/shared)
# libcrypto for `policy pull`: the sha256 of a local policy file is its ETag at the API.
target_link_libraries(activesense PRIVATE as_training as_evaluation as_policy as_wire as_cli_api
                                          OpenSSL::Crypto)
