# Google Benchmark targets (not run by ctest). scripts/bench.sh BUILD_DIR runs them all and prints
# one table; each can also be run alone, e.g. build/benchmarks/bench_phases.
add_executable(bench_pressure bench_pressure.cpp)
target_compile_options(bench_pressure PRIVATE ${NBFLIP_WARNINGS})
target_link_libraries(bench_pressure PRIVATE nbflip_pressure benchmark::benchmark)

# Each solver phase's components on a warmed-up basin_dam state, and whole substeps with every
# phase's seconds from the PhaseTimer, at 64^3 and 128^3; the bunny's mesh SDF.
add_executable(bench_phases bench_phases.cpp)
# Whole frames of basin_dam and dam_break per method.
add_executable(bench_frames bench_frames.cpp)
foreach(target bench_phases bench_frames)
  target_compile_options(${target} PRIVATE ${NBFLIP_WARNINGS})
  target_compile_definitions(${target} PRIVATE NBFLIP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  target_link_libraries(${target} PRIVATE nbflip_solver benchmark::benchmark)
endforeach()

# nbflip-bench: seconds per frame and per phase for each method on any scene file, as a plain
# table (bench_frames covers the example scenes in Google Benchmark's repetition model).
add_executable(nbflip-bench frame_bench.cpp)
target_compile_options(nbflip-bench PRIVATE ${NBFLIP_WARNINGS})
target_compile_definitions(nbflip-bench PRIVATE NBFLIP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(nbflip-bench PRIVATE nbflip_solver)

# bench_roofline: the STREAM triad and each NB-FLIP phase's bytes per substep against it, in one
# process (scripts/bench_table.py prints the roofline table).
add_executable(bench_roofline bench_roofline.cpp)
target_compile_options(bench_roofline PRIVATE ${NBFLIP_WARNINGS})
target_compile_definitions(bench_roofline PRIVATE NBFLIP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(bench_roofline PRIVATE nbflip_solver benchmark::benchmark)

# nbflip-store-bench: claim latency and throughput of a job store with K nodes and N queued jobs
# (the solver left out); the closing measurements of the PostgreSQL store use it.
if(TARGET nbflip_server)
  add_executable(nbflip-store-bench store_bench.cpp)
  target_compile_options(nbflip-store-bench PRIVATE ${NBFLIP_WARNINGS})
  target_link_libraries(nbflip-store-bench PRIVATE nbflip_server)
endif()
