add_executable(activesense main.cpp simulate.cpp)
target_link_libraries(activesense PRIVATE as_config as_policy)
