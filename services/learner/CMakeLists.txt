find_package(SQLite3 REQUIRED)
add_executable(activesense-learner main.cpp learner.cpp store.cpp)
target_include_directories(activesense-learner PRIVATE ${CMAKE_SOURCE_DIR}/services/shared)
target_link_libraries(activesense-learner PRIVATE as_training as_dds SQLite::SQLite3)
