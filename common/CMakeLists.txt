# The libraries under common/, one room each. Dependencies run one way:
# geometry/random -> params -> sim -> estimation -> control -> episode -> training (with lspi and
# config); policy stands alone; config sits on params and policy only (no simulator, filter or
# Eigen: the REST API validates configurations with it); wire (the DDS contract) sits on policy and
# the dds transport; episode_wire joins episode and wire.
add_library(as_base INTERFACE)
target_include_directories(as_base INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})

add_library(as_policy policy/basis.cpp policy/sensing_policy.cpp policy/policy_file.cpp
                      policy/state_json.cpp policy/decision.cpp policy/policy_signature.cpp)
# Installed as activesense::policy (see "The policy package" below), so its include directory is
# its own rather than as_base's, and it links nothing but nlohmann-json and OpenSSL's libcrypto
# (the Ed25519 check of signed policies).
find_package(OpenSSL REQUIRED)
target_include_directories(as_policy PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                            $<INSTALL_INTERFACE:include/activesense>)
target_link_libraries(as_policy PUBLIC nlohmann_json::nlohmann_json OpenSSL::Crypto)
set_target_properties(as_policy PROPERTIES EXPORT_NAME policy OUTPUT_NAME activesense_policy)

# What configures an experiment's episodes, without the code that runs them: the header-only
# parameter structs (sim/params.hpp, estimation/filter_params.hpp, control/control_params.hpp,
# episode/episode_params.hpp) and the start placement's feasibility (sim/start_placement.hpp, pure
# geometry of the parameters). The configuration room, and through it the REST API, stops here.
add_library(as_params sim/start_placement.cpp)
target_link_libraries(as_params PUBLIC as_base)

add_library(as_sim sim/world.cpp)
target_link_libraries(as_sim PUBLIC as_params)

add_library(as_estimation estimation/filter.cpp estimation/ball_lanes.cpp
                          estimation/opponent_view.cpp)
target_link_libraries(as_estimation PUBLIC as_sim Eigen3::Eigen)
# The ball filter's kernels four particles at a time on x86-64 (AVX; chosen at run time where the
# CPU has it): only that file is compiled with -mavx, which enables no FMA, and no multiply-add is
# contracted anywhere in the filter, so both widths give the scalar code's bits (ball_lanes.hpp).
# No PCH there: its flags differ, and it must share no inline code with the rest.
set_source_files_properties(estimation/filter.cpp estimation/ball_lanes.cpp
                            PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
if(ACTIVESENSE_AVX_LANES AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(as_estimation PRIVATE estimation/ball_lanes_avx.cpp)
  set_source_files_properties(estimation/ball_lanes_avx.cpp PROPERTIES
                              COMPILE_OPTIONS "-mavx;-mno-fma;-ffp-contract=off"
                              SKIP_PRECOMPILE_HEADERS ON)
  target_compile_definitions(as_estimation PRIVATE ACTIVESENSE_AVX_LANES=1)
endif()

add_library(as_control control/controllers.cpp)
target_link_libraries(as_control PUBLIC as_estimation as_policy)

add_library(as_episode episode/episode.cpp episode/batch.cpp episode/entropy_prediction.cpp)
target_link_libraries(as_episode PUBLIC as_control Threads::Threads nlohmann_json::nlohmann_json)

add_library(as_config config/experiment_config.cpp)
target_link_libraries(as_config PUBLIC as_params as_policy nlohmann_json::nlohmann_json)

add_library(as_lspi lspi/lspi.cpp)
target_link_libraries(as_lspi PUBLIC as_base Eigen3::Eigen Threads::Threads)
# LSTDQ's sums a vector at a time (lspi/dense_rows.hpp; chosen at run time where the CPU has AVX2
# or AVX-512F): only those files are compiled for the wider instruction sets, with no multiply-add
# contracted, so every width gives the sparse loop's bits. The same option as the filter's lanes.
if(ACTIVESENSE_AVX_LANES AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(as_lspi PRIVATE lspi/dense_rows_avx2.cpp lspi/dense_rows_avx512.cpp)
  set_source_files_properties(lspi/dense_rows_avx2.cpp PROPERTIES
                              COMPILE_OPTIONS "-mavx2;-mno-fma;-ffp-contract=off"
                              SKIP_PRECOMPILE_HEADERS ON)
  set_source_files_properties(lspi/dense_rows_avx512.cpp PROPERTIES
                              COMPILE_OPTIONS "-mavx512f;-mprefer-vector-width=512;-ffp-contract=off"
                              SKIP_PRECOMPILE_HEADERS ON)
  target_compile_definitions(as_lspi PRIVATE ACTIVESENSE_LSPI_VECTOR_ROWS=1)
endif()

# The learning protocol (samples from episodes, batches, LSPI) and the sample files LSPI reads:
# shared by the CLI and the learner.
add_library(as_training training/samples.cpp training/feature_samples.cpp training/trainer.cpp)
target_link_libraries(as_training PUBLIC as_config as_episode as_lspi)

# Strategy comparisons and baseline sweeps (the paper's section V).
add_library(as_evaluation evaluation/evaluation.cpp evaluation/paired.cpp
                          evaluation/experiment_evaluation.cpp)
target_link_libraries(as_evaluation PUBLIC as_config as_episode)

# The DDS transport (wrapper, QoS presets): carries the proto types, knows no message.
add_library(as_dds dds/dds.cpp)
# OpenSSL reads a secure mode's identity certificate before Cyclone does (its errors say more).
target_link_libraries(as_dds PUBLIC as_base as_proto CycloneDDS::ddsc PRIVATE OpenSSL::Crypto ${CMAKE_DL_LIBS})

# The wire contract: every message's C++ type, encoding and validation, topic names and QoS,
# validated ids and states. Links nothing of the simulator, the filter or Eigen (the REST API
# links it alone).
add_library(as_wire wire/experiment_id.cpp wire/messages.cpp wire/submission_fingerprint.cpp)
target_link_libraries(as_wire PUBLIC as_base as_policy as_proto as_dds nlohmann_json::nlohmann_json)

# EpisodeResult on the wire: the one place that sees both the episode room and the contract.
add_library(as_episode_wire episode/episode_wire.cpp)
target_link_libraries(as_episode_wire PUBLIC as_episode as_wire)

# The contract, the transport and the configuration must never reach the simulator, the filter,
# the controllers, the episode room or Eigen (the REST API links them alone and validates
# configurations with as_config): checked over their whole link closure at configure time.
function(activesense_forbid_links target)
  set(seen "")
  set(todo ${target})
  while(todo)
    list(POP_FRONT todo t)
    if(t IN_LIST seen OR NOT TARGET ${t})
      continue()
    endif()
    list(APPEND seen ${t})
    if(t IN_LIST ARGN)
      message(FATAL_ERROR "${target} must not link ${t} (see common/CMakeLists.txt)")
    endif()
    get_target_property(libs ${t} INTERFACE_LINK_LIBRARIES)
    if(libs)
      list(APPEND todo ${libs})
    endif()
    get_target_property(type ${t} TYPE)
    if(NOT type STREQUAL "INTERFACE_LIBRARY")
      get_target_property(libs ${t} LINK_LIBRARIES)
      if(libs)
        list(APPEND todo ${libs})
      endif()
    endif()
  endwhile()
endfunction()
foreach(t as_dds as_wire)
  activesense_forbid_links(${t} as_episode as_sim as_estimation as_control as_config
                           as_training Eigen3::Eigen)
endforeach()
# The policy room is what a robot links: nlohmann-json, libcrypto and nothing else of the project.
activesense_forbid_links(as_policy as_params as_sim as_estimation as_control as_episode as_config
                         as_lspi as_training as_evaluation as_dds as_wire as_proto
                         CycloneDDS::ddsc SQLite::SQLite3 Eigen3::Eigen Threads::Threads)
activesense_forbid_links(as_config as_episode as_sim as_estimation as_control as_lspi
                         as_training as_evaluation Eigen3::Eigen)

# The policy package: `cmake --install BUILD --component policy --prefix P` installs the policy
# room's headers (with the two headers they include, status/result.hpp and random/rng.hpp) under
# P/include/activesense, its static library under P/lib and activesenseConfig.cmake (+ version
# file) under P/lib/cmake/activesense; find_package(activesense) then gives activesense::policy.
# It is the only component the project installs, so a plain `cmake --install` installs the same.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(activesense_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/activesense)
install(TARGETS as_policy EXPORT activesensePolicyTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT policy)
install(FILES policy/augmented_state.hpp policy/basis.hpp policy/decision.hpp
              policy/policy_file.hpp policy/policy_signature.hpp policy/sensing_policy.hpp
              policy/state_json.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/activesense/policy COMPONENT policy)
install(FILES status/result.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/activesense/status
        COMPONENT policy)
install(FILES random/rng.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/activesense/random
        COMPONENT policy)
install(EXPORT activesensePolicyTargets NAMESPACE activesense:: FILE activesenseTargets.cmake
        DESTINATION ${activesense_cmake_dir} COMPONENT policy)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/activesenseConfig.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/activesenseConfig.cmake
                              INSTALL_DESTINATION ${activesense_cmake_dir})
# 0.x: a new minor version may change the format or the API, so only the same minor matches.
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/activesenseConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/activesenseConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/activesenseConfigVersion.cmake
        DESTINATION ${activesense_cmake_dir} COMPONENT policy)
