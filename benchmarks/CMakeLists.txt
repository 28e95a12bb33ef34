# Google Benchmark targets (not run by ctest). Run e.g. build/benchmarks/bench_pressure.
add_executable(bench_pressure bench_pressure.cpp)
target_compile_options(bench_pressure PRIVATE ${NBFLIP_WARNINGS})
target_link_libraries(bench_pressure PRIVATE nbflip_pressure benchmark::benchmark)

# nbflip-bench: seconds per frame and per phase for each method on a scene (a table, not
# Google Benchmark: a frame is too long and too stateful for its repetition model).
add_executable(nbflip-bench frame_bench.cpp)
target_compile_options(nbflip-bench PRIVATE ${NBFLIP_WARNINGS})
target_compile_definitions(nbflip-bench PRIVATE NBFLIP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(nbflip-bench PRIVATE nbflip_solver)
