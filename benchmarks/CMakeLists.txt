# Google Benchmark targets (not run by ctest). Run e.g. build/benchmarks/bench_pressure.
add_executable(bench_pressure bench_pressure.cpp)
target_compile_options(bench_pressure PRIVATE ${NBFLIP_WARNINGS})
target_link_libraries(bench_pressure PRIVATE nbflip_pressure benchmark::benchmark)
