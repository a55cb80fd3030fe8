add_executable(activesense main.cpp simulate.cpp train.cpp)
target_link_libraries(activesense PRIVATE as_training as_policy)
