# libFuzzer targets (ACTIVESENSE_FUZZ=ON, clang): one per entry point of hostile bytes. Each
# links only the library it fuzzes; scripts/fuzz builds `fuzz_targets` and runs them with the
# corpora under corpus/<target>/.
function(activesense_fuzzer name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${F_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzz_targets ${name})
endfunction()

add_custom_target(fuzz_targets)
activesense_fuzzer(fuzz_config LIBS as_config)
activesense_fuzzer(fuzz_policy LIBS as_policy)
activesense_fuzzer(fuzz_signed_policy LIBS as_policy)
activesense_fuzzer(fuzz_samples LIBS as_training)
activesense_fuzzer(fuzz_feature_samples LIBS as_training)
activesense_fuzzer(fuzz_wire LIBS as_wire)
activesense_fuzzer(fuzz_submission LIBS as_api)
activesense_fuzzer(fuzz_page_token LIBS as_api)
activesense_fuzzer(fuzz_http LIBS as_api)
activesense_fuzzer(fuzz_eval_task LIBS as_evaluation)
