add_executable(activesense main.cpp simulate.cpp train.cpp lspi_command.cpp evaluate.cpp)
target_link_libraries(activesense PRIVATE as_training as_evaluation as_policy)
