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
# Frame by frame around a watched far kick, filter vs the reference observer
# (docs/kick-far-2026-12-24.md); the trial and observers are the premise test's (tests/support).
if(TARGET as_kick_trial)
  add_executable(kick_trace kick_trace.cpp)
  target_link_libraries(kick_trace PRIVATE as_kick_trial)
  add_test(NAME KickTrace.Help COMMAND kick_trace --help)
  set_tests_properties(KickTrace.Help PROPERTIES PASS_REGULAR_EXPRESSION "usage: kick_trace")
  # Refusals are matched by their message (a crash prints none), each a bad input tried.
  foreach(bad "bogus;unknown argument '--bogus'" "help_then_bogus;unknown argument '--bogus'"
          "trials_zero;--trials needs a count from 1 to 100000, got '0'"
          "trials_text;--trials needs a count from 1 to 100000, got 'abc'"
          "trials_huge;--trials needs a count from 1 to 100000, got '99999999999999999999'"
          "trials_missing;--trials needs a count from 1 to 100000, got ''"
          "variants_with_trials;--variants reads the premise test's 200 trials; --trials does not apply")
    list(GET bad 0 name)
    list(GET bad 1 message)
    set(args_bogus --bogus)
    set(args_help_then_bogus --help --bogus)
    set(args_trials_zero --trials 0)
    set(args_trials_text --trials abc)
    set(args_trials_huge --trials 99999999999999999999)
    set(args_trials_missing --trials)
    set(args_variants_with_trials --variants --trials 20)
    add_test(NAME KickTrace.Refuses.${name} COMMAND kick_trace ${args_${name}})
    string(REPLACE "-" "\\-" message_regex "${message}")
    set_tests_properties(KickTrace.Refuses.${name} PROPERTIES PASS_REGULAR_EXPRESSION
                         "kick_trace: ${message_regex}")
  endforeach()
  # A short run (the first 20 seeds: 10 far trials, under a second) prints a trace and its totals.
  add_test(NAME KickTrace.ShortRun COMMAND kick_trace --trials 20)
  set_tests_properties(KickTrace.ShortRun PROPERTIES PASS_REGULAR_EXPRESSION
                       "frame 0 is the one before the kick.*far trials \\(95-150 cm when the conditions part\\) of the first 20: [1-9]")
  # The variants of the reference observer (about 11 s in the release build, so labelled slow):
  # the table's first and last rows.
  add_test(NAME KickTrace.Variants COMMAND kick_trace --variants)
  set_tests_properties(KickTrace.Variants PROPERTIES LABELS slow PASS_REGULAR_EXPRESSION
                       "reference \\(none\\) +[0-9]+ +[0-9]+.*all \\+ \\(d\\) +[0-9]+ +[0-9]+")
endif()
