add_executable(activesense-worker main.cpp)
target_include_directories(activesense-worker PRIVATE ${CMAKE_SOURCE_DIR}/services/shared)
target_link_libraries(activesense-worker PRIVATE as_evaluation as_episode_wire)
