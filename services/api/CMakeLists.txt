# activesense-api: the REST front-end and results database. Links the wire contract, the policy
# file and the configuration (for validation); never the simulator, filter, episode room or Eigen.
find_package(OpenSSL REQUIRED)
find_package(ZLIB REQUIRED)
add_library(as_api results_db.cpp page_token.cpp crypto.cpp access_tokens.cpp metrics.cpp
                   submission.cpp server.cpp assignment.cpp bridge.cpp dashboard_files.cpp)
target_include_directories(as_api PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
                                         ${CMAKE_SOURCE_DIR}/services/shared)
target_link_libraries(as_api PUBLIC as_wire as_policy as_config PkgConfig::HTTPLIB
                                    SQLite::SQLite3 OpenSSL::Crypto ZLIB::ZLIB Threads::Threads)
# The dashboard's files are read from disk at run time (no build step): from the source tree when
# run from the build tree, from PREFIX/share/activesense/dashboard once installed.
set_property(SOURCE dashboard_files.cpp APPEND PROPERTY COMPILE_DEFINITIONS
             ACTIVESENSE_DASHBOARD_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/dashboard")
add_executable(activesense-api main.cpp)
target_link_libraries(activesense-api PRIVATE as_api)
# The API validates configurations but never runs an episode: checked over its link closure.
activesense_forbid_links(as_api as_episode as_sim as_estimation as_control as_lspi as_training
                         as_evaluation Eigen3::Eigen)
# `cmake --install build --component api`: the API and its dashboard (left out of a plain install,
# which is the policy package's).
install(TARGETS activesense-api RUNTIME DESTINATION bin COMPONENT api EXCLUDE_FROM_ALL)
install(FILES dashboard/index.html dashboard/dashboard.js dashboard/dashboard.css
        DESTINATION share/activesense/dashboard COMPONENT api EXCLUDE_FROM_ALL)
