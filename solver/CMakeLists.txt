# The solver library, built from one component per concept folder (see cmake/NbflipHelpers.cmake).
# BadInput / Failure (solver/errors/Errors.h): header only, for every component that reports either.
nbflip_component(errors)
nbflip_component(grid DEPS Eigen3::Eigen TBB::tbb)
nbflip_component(scene DEPS nbflip_grid nlohmann_json::nlohmann_json)
find_package(assimp 5.2 REQUIRED)  # mesh files: OBJ, STL and PLY, ascii and binary
nbflip_component(shapes DEPS nbflip_errors nbflip_grid nbflip_scene OpenVDB::openvdb TBB::tbb assimp::assimp)
target_compile_definitions(nbflip_shapes PRIVATE
                           NBFLIP_DATA_DIR_FROM_BIN="${NBFLIP_DATA_DIR_FROM_BIN}")
nbflip_component(particles DEPS nbflip_grid TBB::tbb)
nbflip_component(transfer DEPS nbflip_grid nbflip_particles TBB::tbb)
nbflip_component(levelset DEPS nbflip_grid nbflip_particles TBB::tbb)
# The traces of grid and particle advection (the stencil clamps of PointBatch.h) and the
# pressure assembly's face terms vectorise only when GCC may assume floating-point operations do
# not trap: it otherwise keeps selects whose arms it sank into branches. The same results, bit
# for bit; README.md, "Build flags".
set_source_files_properties(levelset/Advection.cpp pressure/PoissonSystem.cpp
                            PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
nbflip_component(pressure DEPS nbflip_grid nbflip_scene TBB::tbb)  # Scene.h: PressureSettings
nbflip_component(io DEPS nbflip_grid nbflip_particles nbflip_scene OpenVDB::openvdb TBB::tbb
                 hdf5::hdf5_cpp hdf5::hdf5 PNG::PNG nlohmann_json::nlohmann_json)

# nbflip_solver: the step as named phases (LiquidSolver.cpp) and the frame loop that runs it,
# writes outputs and checkpoints (sim/), on top of every component.
file(GLOB sim_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/sim/*.cpp")
add_library(nbflip_solver STATIC LiquidSolver.cpp ${sim_sources})
target_include_directories(nbflip_solver PUBLIC "${CMAKE_SOURCE_DIR}")
target_compile_options(nbflip_solver PRIVATE ${NBFLIP_WARNINGS})
target_link_libraries(nbflip_solver PUBLIC nbflip_errors nbflip_grid nbflip_scene nbflip_shapes
                      nbflip_particles nbflip_transfer nbflip_levelset nbflip_pressure nbflip_io
                      nlohmann_json::nlohmann_json TBB::tbb)
