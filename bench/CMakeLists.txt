# Benchmarks: plain harnesses that print measured figures; never run as tests.
add_executable(bench_episode episode_bench.cpp)
target_link_libraries(bench_episode PRIVATE as_config)
