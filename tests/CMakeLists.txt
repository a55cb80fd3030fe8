# Tests mirror common/ and services/. Statistical tests over hundreds of episodes carry the label
# "slow" (they run in the release build only).
include(GoogleTest)

# Extra compile options for the test files only (not the code they test): scripts/test compiles
# them at -O0 in the sanitizer builds, where the libraries and services stay at -O1 (the reasons and
# numbers are there).
set(ACTIVESENSE_TEST_CXX_FLAGS "" CACHE STRING "Extra compile options for the test executables")
separate_arguments(activesense_test_options UNIX_COMMAND "${ACTIVESENSE_TEST_CXX_FLAGS}")
if(ACTIVESENSE_PCH)
  activesense_pch_carrier(as_test_pch
                          HEADERS ${activesense_pch_std_headers} <gtest/gtest.h> <Eigen/Dense>
                          LIBS GTest::gtest nlohmann_json::nlohmann_json Eigen3::Eigen
                          OPTIONS ${activesense_test_options})
endif()

function(activesense_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  # The ThreadSanitizer build checks the threaded services (the learner's receive thread, main
  # thread and checkpointer; the worker's heartbeat thread) through the tests labelled "services".
  if(ACTIVESENSE_TSAN AND NOT "services" IN_LIST T_LABELS)
    return()
  endif()
  # scripts/test runs the tests labelled "slow" in the release build only: the sanitizer builds do
  # not build them.
  if(ACTIVESENSE_SANITIZE AND "slow" IN_LIST T_LABELS)
    return()
  endif()
  add_executable(${name} ${T_SOURCES})
  target_compile_options(${name} PRIVATE ${activesense_test_options})
  if(ACTIVESENSE_PCH)
    target_precompile_headers(${name} REUSE_FROM as_test_pch)
  endif()
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    ACTIVESENSE_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/data"
    ACTIVESENSE_CLI="$<TARGET_FILE:activesense>"
    ACTIVESENSE_LEARNER="$<TARGET_FILE:activesense-learner>"
    ACTIVESENSE_WORKER="$<TARGET_FILE:activesense-worker>"
    ACTIVESENSE_API="$<TARGET_FILE:activesense-api>"
    ACTIVESENSE_MAKE_CERTS="${CMAKE_SOURCE_DIR}/scripts/make-certs")
  gtest_discover_tests(${name} PROPERTIES LABELS "${T_LABELS}" DISCOVERY_TIMEOUT 60)
endfunction()

activesense_test(test_sim SOURCES sim/world_test.cpp LIBS as_sim)
activesense_test(test_sim_opponent SOURCES sim/opponent_test.cpp LIBS as_sim)
activesense_test(test_estimation SOURCES estimation/filter_test.cpp LIBS as_control)
# The kernels themselves against a plain Eigen IMM, at both widths.
activesense_test(test_ball_modes_mix SOURCES estimation/ball_modes_mix_test.cpp LIBS as_estimation)
# The ball gate's rule over one particle's modes.
activesense_test(test_ball_gate SOURCES estimation/ball_gate_test.cpp LIBS as_estimation)
activesense_test(test_kick_tracking SOURCES estimation/kick_tracking_test.cpp LIBS as_kick_trial)
# scripts/kick_false_alarms' refusals of bad input and a two-episode run of the real CLI.
if(TARGET activesense)
  add_test(NAME KickFalseAlarms.RefusesBadInputAndCounts
           COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/estimation/kick_false_alarms_test.py
                   ${CMAKE_SOURCE_DIR}/scripts/kick_false_alarms $<TARGET_FILE:activesense>)
endif()
activesense_test(test_opponent_view SOURCES estimation/opponent_view_test.cpp LIBS as_estimation)
activesense_test(test_control SOURCES control/controller_test.cpp LIBS as_control)
activesense_test(test_policy SOURCES policy/policy_test.cpp LIBS as_policy)
activesense_test(test_policy_signature SOURCES policy/signature_test.cpp LIBS as_policy)
# `policy act` and `policy pull` as processes, pull against a running service (DDS domain 198).
activesense_test(test_policy_cli SOURCES policy/robot_cli_test.cpp LIBS as_policy SQLite::SQLite3
                 PkgConfig::HTTPLIB)
if(TARGET test_policy_cli)
  add_dependencies(test_policy_cli activesense activesense-api activesense-learner
                   activesense-worker)
endif()
# HTTPS end to end with certificates the test makes (DDS domains 103-104).
activesense_test(test_tls SOURCES api/tls_test.cpp LIBS as_policy SQLite::SQLite3 PkgConfig::HTTPLIB)
if(TARGET test_tls)
  add_dependencies(test_tls activesense activesense-api activesense-learner activesense-worker)
endif()
# The installed package built against by tests/policy_consumer (DDS domain 197). Release builds
# only: under the sanitizers the installed library carries their instrumentation, which a
# consumer built with plain flags cannot link (the package is installed from a release build).
if(NOT ACTIVESENSE_SANITIZE AND NOT ACTIVESENSE_TSAN)
  activesense_test(test_policy_install SOURCES policy/install_test.cpp LIBS as_policy
                   SQLite::SQLite3 PkgConfig::HTTPLIB)
  string(TOLOWER "${CMAKE_BUILD_TYPE}" activesense_build_type_lower)
  target_compile_definitions(test_policy_install PRIVATE
    ACTIVESENSE_CMAKE="${CMAKE_COMMAND}" ACTIVESENSE_BUILD_DIR="${CMAKE_BINARY_DIR}"
    ACTIVESENSE_CONSUMER_DIR="${CMAKE_CURRENT_SOURCE_DIR}/policy_consumer"
    ACTIVESENSE_CXX_COMPILER="${CMAKE_CXX_COMPILER}"
    ACTIVESENSE_BUILD_TYPE_LOWER="${activesense_build_type_lower}")
  add_dependencies(test_policy_install as_policy activesense activesense-api activesense-learner
                   activesense-worker)
endif()
activesense_test(test_episode SOURCES episode/episode_test.cpp LIBS as_config as_episode)
activesense_test(test_episode_opponent SOURCES episode/opponent_episode_test.cpp
                 LIBS as_config as_episode LABELS slow)
activesense_test(test_tradeoff SOURCES episode/tradeoff_test.cpp LIBS as_config as_episode
                 LABELS slow)
activesense_test(test_config SOURCES config/config_test.cpp LIBS as_config)
activesense_test(test_status SOURCES status/result_test.cpp LIBS as_base)
activesense_test(test_random SOURCES random/rng_test.cpp LIBS as_base)
activesense_test(test_geometry SOURCES geometry/geometry_test.cpp LIBS as_base)
activesense_test(test_wire SOURCES wire/experiment_id_test.cpp wire/messages_test.cpp
                 wire/submission_fingerprint_test.cpp LIBS as_wire
                 LABELS services)
activesense_test(test_episode_wire SOURCES wire/episode_wire_test.cpp LIBS as_episode_wire)
activesense_test(test_cli SOURCES cli/cli_test.cpp LIBS as_base)
if(TARGET test_cli)
  add_dependencies(test_cli activesense activesense-learner activesense-worker)
endif()
# The CLI's HTTP client and commands against an in-test cpp-httplib server (real sockets).
activesense_test(test_cli_api SOURCES cli_api/api_client_test.cpp
                 LIBS as_cli_api as_policy PkgConfig::HTTPLIB LABELS services)
if(TARGET test_cli_api)
  add_dependencies(test_cli_api activesense)
endif()
# ... and against the real activesense-api (when it is part of the build).
if(TARGET activesense-api)
  activesense_test(test_cli_e2e SOURCES cli_api/cli_e2e_test.cpp LIBS as_policy LABELS services)
  if(TARGET test_cli_e2e)
    target_compile_definitions(test_cli_e2e PRIVATE
      ACTIVESENSE_API_BINARY="$<TARGET_FILE:activesense-api>")
    add_dependencies(test_cli_e2e activesense activesense-api)
  endif()
endif()

find_package(ZLIB REQUIRED)
add_library(as_test_support support/lstdq_synthetic.cpp)
target_include_directories(as_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(as_test_support PUBLIC as_lspi ZLIB::ZLIB)
if(ACTIVESENSE_PCH)
  target_precompile_headers(as_test_support REUSE_FROM as_pch)
endif()
# The premise test's kick trial and reference observers, shared with bench/kick_trace.
add_library(as_kick_trial support/kick_trial.cpp)
target_include_directories(as_kick_trial PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(as_kick_trial PUBLIC as_control as_episode)
activesense_test(test_kick_trial SOURCES support/kick_trial_test.cpp LIBS as_kick_trial)
activesense_test(test_lspi SOURCES lspi/lspi_test.cpp LIBS as_test_support)
activesense_test(test_lstdq_synthetic SOURCES support/lstdq_synthetic_test.cpp LIBS as_test_support)
activesense_test(test_training SOURCES training/training_test.cpp training/feature_samples_test.cpp
                 LIBS as_training)
activesense_test(test_evaluation SOURCES evaluation/evaluation_test.cpp evaluation/paired_test.cpp
                 evaluation/experiment_evaluation_test.cpp LIBS as_evaluation)
# The report's paired reading (scripts/results_pairing.py), with the standard library's unittest.
add_test(NAME ResultsReport.PairingRefusesOtherEpisodes
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/evaluation/results_pairing_test.py)
activesense_test(test_dds SOURCES dds/dds_test.cpp LIBS as_wire LABELS services)
activesense_test(test_worker SOURCES dds/worker_test.cpp LIBS as_evaluation as_episode_wire
                 LABELS services)
add_dependencies(test_worker activesense-worker)
activesense_test(test_submit_dds SOURCES dds/submit_dds_test.cpp LIBS as_wire LABELS services)
add_dependencies(test_submit_dds activesense)
activesense_test(test_hostile_messages SOURCES dds/hostile_messages_test.cpp LIBS as_wire
                 LABELS services)
add_dependencies(test_hostile_messages activesense-learner)
activesense_test(test_store SOURCES services/store_test.cpp LIBS as_learner as_episode_wire
                 LABELS services)
activesense_test(test_inbox SOURCES services/inbox_test.cpp LIBS as_learner as_episode_wire
                 LABELS services)
activesense_test(test_distributed SOURCES services/distributed_test.cpp LIBS as_episode_wire
                 SQLite::SQLite3 LABELS services)
add_dependencies(test_distributed activesense activesense-learner activesense-worker)
activesense_test(test_learner_rooms SOURCES learner/lease_scheduler_test.cpp
                 learner/experiment_run_test.cpp learner/evaluation_phase_test.cpp
                 shared/log_repeats_test.cpp LIBS as_learner
                 as_episode_wire LABELS services)
activesense_test(test_secure_mode SOURCES services/secure_mode_test.cpp
                 LIBS as_episode_wire SQLite::SQLite3 PkgConfig::HTTPLIB LABELS services)
activesense_test(test_worker_identity SOURCES services/worker_identity_test.cpp
                 LIBS as_learner as_episode_wire SQLite::SQLite3 PkgConfig::HTTPLIB LABELS services)
activesense_test(test_isolation SOURCES services/isolation_test.cpp
                 LIBS as_episode_wire SQLite::SQLite3 LABELS services)
activesense_test(test_learner_service SOURCES services/learner_service_test.cpp
                 LIBS as_episode_wire SQLite::SQLite3 LABELS services)
add_dependencies(test_learner_service activesense activesense-learner activesense-worker)
activesense_test(test_api SOURCES api/api_test.cpp api/assignment_test.cpp api/bridge_test.cpp
                 api/dashboard_route_test.cpp
                 LIBS as_api SQLite::SQLite3 LABELS services)
if(TARGET test_api)
  add_dependencies(test_api activesense-api activesense)
  # GCC 12's libstdc++ <regex> (the exposition-format parser) trips a false maybe-uninitialized
  # inside std::function under -O2 with the sanitizers; the warning is the library's, not ours.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(test_api PRIVATE -Wno-maybe-uninitialized)
  endif()
endif()
# Bearer tokens: the route × credential matrix, hostile headers, rates (DDS domains 105-106).
activesense_test(test_api_auth SOURCES api/auth_test.cpp LIBS SQLite::SQLite3 PkgConfig::HTTPLIB
                 LABELS services)
if(TARGET test_api_auth)
  add_dependencies(test_api_auth activesense-api)
endif()
# Crash safety (issue #17): the API killed with SIGKILL during bursts of submissions, 20 times,
# with a learner and a worker running the experiments (DDS domain 107); after each kill the file
# is intact and every acknowledged submission is there. About a minute: label slow.
add_test(NAME ApiCrashSafety.KillNineDuringSubmissions
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/api/crash_safety_test.py
                 --api $<TARGET_FILE:activesense-api> --learner $<TARGET_FILE:activesense-learner>
                 --worker $<TARGET_FILE:activesense-worker> --domain 107 --rounds 20 --seed 1)
set_tests_properties(ApiCrashSafety.KillNineDuringSubmissions PROPERTIES LABELS slow TIMEOUT 600)
activesense_test(test_api_end_to_end SOURCES api/end_to_end_test.cpp LIBS as_api SQLite::SQLite3
                 LABELS services)
if(TARGET test_api_end_to_end)
  add_dependencies(test_api_end_to_end activesense-api activesense activesense-learner
                   activesense-worker)
endif()
activesense_test(test_evaluation_phase SOURCES services/evaluation_phase_test.cpp
                 LIBS as_episode_wire SQLite::SQLite3 LABELS services)
add_dependencies(test_evaluation_phase activesense activesense-learner activesense-worker)
activesense_test(test_claims SOURCES services/claims_test.cpp LIBS as_episode_wire
                 SQLite::SQLite3 LABELS services)
add_dependencies(test_claims activesense-learner activesense-worker)

# The dashboard in Debian's headless Chromium (tests/browser/dashboard_test.py: python3-selenium,
# chromium-driver; scripts/setup installs them). Labelled "slow" so that scripts/test runs it in the
# release build only, and "browser". Debian's own python3, where python3-selenium lives (a python3
# earlier on PATH, e.g. pyenv's, lacks it). Screenshots and logs: build/…/tests/browser-artefacts.
if(TARGET activesense-api AND TARGET activesense-learner AND TARGET activesense-worker)
  find_program(ACTIVESENSE_DEBIAN_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(NOT ACTIVESENSE_DEBIAN_PYTHON3)
    set(ACTIVESENSE_DEBIAN_PYTHON3 /usr/bin/python3)  # fails loudly: run scripts/setup
  endif()
  add_test(NAME Browser.Dashboard
           COMMAND ${ACTIVESENSE_DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/browser/dashboard_test.py
                   --api $<TARGET_FILE:activesense-api>
                   --learner $<TARGET_FILE:activesense-learner>
                   --worker $<TARGET_FILE:activesense-worker>
                   --out ${CMAKE_CURRENT_BINARY_DIR}/browser-artefacts --domain 200)
  set_tests_properties(Browser.Dashboard PROPERTIES LABELS "slow;browser" TIMEOUT 900)
endif()

# deploy/ checked as files (container images cannot be built here): every manifest, the compose
# file and the Dockerfile against the built binaries' flags, the API's routes (a running API on DDS
# domain 221), the repository's files and deploy/cyclonedds/unicast.xml; then broken copies, one
# fault each, that the checker must name; the runtime stage's contents started on their own (in a
# chroot when root, DDS domain 223); the base manifests' command lines running a small experiment
# on loopback (domain 223 too: the two tests take turns). Debian's python3 with python3-yaml.
if(TARGET activesense-api AND TARGET activesense-learner AND TARGET activesense-worker)
  find_program(ACTIVESENSE_DEBIAN_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(NOT ACTIVESENSE_DEBIAN_PYTHON3)
    set(ACTIVESENSE_DEBIAN_PYTHON3 /usr/bin/python3)  # fails loudly: run scripts/setup
  endif()
  set(activesense_deploy_check
      ${ACTIVESENSE_DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/deploy/check_deploy.py
      --repo ${CMAKE_SOURCE_DIR}
      --api $<TARGET_FILE:activesense-api> --learner $<TARGET_FILE:activesense-learner>
      --worker $<TARGET_FILE:activesense-worker> --cli $<TARGET_FILE:activesense>)
  add_test(NAME Deploy.FilesMatchTheProject COMMAND ${activesense_deploy_check} --domain 221)
  add_test(NAME Deploy.CheckerNamesEveryFault COMMAND ${activesense_deploy_check} --domain 222
           --self-test)
  add_test(NAME Deploy.RuntimeStageRunsOnItsOwn COMMAND ${activesense_deploy_check} --domain 223
           --runtime-dir ${CMAKE_CURRENT_BINARY_DIR}/deploy-runtime --build-dir ${CMAKE_BINARY_DIR}
           --cmake ${CMAKE_COMMAND})
  add_test(NAME Deploy.ManifestCommandsRunAnExperiment COMMAND ${activesense_deploy_check}
           --domain 223 --cluster)
  set_tests_properties(Deploy.FilesMatchTheProject Deploy.CheckerNamesEveryFault
                       Deploy.RuntimeStageRunsOnItsOwn Deploy.ManifestCommandsRunAnExperiment
                       PROPERTIES LABELS deploy TIMEOUT 300)
  set_tests_properties(Deploy.RuntimeStageRunsOnItsOwn Deploy.ManifestCommandsRunAnExperiment
                       PROPERTIES RESOURCE_LOCK activesense-dds-domain-223)
  # scripts/run's bad environment and arguments, refused before anything is installed or built.
  add_test(NAME Deploy.RunScriptRefusesBadSettings
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/run_script_test.sh ${CMAKE_SOURCE_DIR})
  set_tests_properties(Deploy.RunScriptRefusesBadSettings PROPERTIES LABELS deploy TIMEOUT 60)
endif()

# Several hosts in network namespaces (tests/netns/multihost_test.py): API and learner in one,
# workers in others, a bridge in a namespace of its own; multicast, then unicast-only discovery
# (deploy/cyclonedds/unicast.xml) with multicast dropped by the bridge; a worker namespace cut off
# and linked up again; workers added mid-experiment; two experiments side by side. Needs root and
# `ip netns` (skipped otherwise); DDS domains 216-219 (inside the namespaces only). Logs:
# build/…/tests/netns-artefacts.
if(TARGET activesense-api AND TARGET activesense-learner AND TARGET activesense-worker)
  add_test(NAME NetNs.MultiHost
           COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/netns/multihost_test.py
                   --api $<TARGET_FILE:activesense-api>
                   --learner $<TARGET_FILE:activesense-learner>
                   --worker $<TARGET_FILE:activesense-worker>
                   --cli $<TARGET_FILE:activesense>
                   --unicast-xml ${PROJECT_SOURCE_DIR}/deploy/cyclonedds/unicast.xml
                   --work-dir ${CMAKE_CURRENT_BINARY_DIR}/netns-artefacts --domain 216
                   --deadline-s 840)
  set_tests_properties(NetNs.MultiHost PROPERTIES LABELS "netns;slow;root" TIMEOUT 900
                       SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
endif()
