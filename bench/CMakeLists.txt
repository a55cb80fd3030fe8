# Benchmarks: plain harnesses that print measured figures; never run as tests.
add_executable(bench_episode episode_bench.cpp)
target_link_libraries(bench_episode PRIVATE as_config as_episode)

add_executable(bench_lstdq lstdq_bench.cpp)
target_link_libraries(bench_lstdq PRIVATE as_test_support)
target_compile_definitions(bench_lstdq PRIVATE ACTIVESENSE_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/data")
# What a read-modify-write of LSTDQ's sums costs by its width (issue #18's floor).
add_executable(bench_row_adds row_adds_bench.cpp)
set_source_files_properties(row_adds_bench.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
add_executable(bench_ingest ingest_bench.cpp)
target_link_libraries(bench_ingest PRIVATE as_episode_wire)
add_executable(bench_learner_batch learner_batch_bench.cpp)
target_link_libraries(bench_learner_batch PRIVATE as_learner as_episode_wire)
add_executable(bench_transport transport_bench.cpp)
target_link_libraries(bench_transport PRIVATE as_episode_wire)
# The bare cpp-httplib peer of scripts/bench_api (the API's server settings, bytes from memory).
add_executable(bench_api_peer_server api_peer_server.cpp)
target_include_directories(bench_api_peer_server PRIVATE ${CMAKE_SOURCE_DIR}/services/shared)
target_link_libraries(bench_api_peer_server PRIVATE as_base PkgConfig::HTTPLIB Threads::Threads)
# bench_episode's argument checks and its fingerprint on 1 vs 2 threads (no timing asserted).
add_test(NAME BenchEpisode.ArgumentsAndFingerprint
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/bench_episode_test.sh $<TARGET_FILE:bench_episode>
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
add_test(NAME BenchRowAdds.ArgumentsAndBits
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/bench_row_adds_test.sh $<TARGET_FILE:bench_row_adds>
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# Frame by frame around a watched far kick, filter vs an ideal observer (docs/kick-far-2026-12-24.md).
add_executable(kick_trace kick_trace.cpp)
target_link_libraries(kick_trace PRIVATE as_control as_episode)
add_test(NAME KickTrace.Help COMMAND kick_trace --help)
set_tests_properties(KickTrace.Help PROPERTIES PASS_REGULAR_EXPRESSION "usage: kick_trace")
add_test(NAME KickTrace.RefusesArguments COMMAND kick_trace --bogus)
set_tests_properties(KickTrace.RefusesArguments PROPERTIES WILL_FAIL TRUE)
