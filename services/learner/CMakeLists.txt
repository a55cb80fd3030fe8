find_package(SQLite3 REQUIRED)
# The learner as a library (its rooms and loop), so benchmarks and tests use the very code it runs.
add_library(as_learner learner.cpp learner_ingest.cpp learner_messages.cpp inbox.cpp lease_scheduler.cpp
                       experiment_run.cpp submission.cpp store.cpp learner_evaluation.cpp
                       evaluation_phase.cpp evaluation_store.cpp)
target_include_directories(as_learner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
                                             ${CMAKE_SOURCE_DIR}/services/shared)
target_link_libraries(as_learner PUBLIC as_training as_evaluation as_dds as_wire SQLite::SQLite3)
add_executable(activesense-learner main.cpp)
target_link_libraries(activesense-learner PRIVATE as_learner)
