cmake_minimum_required(VERSION 3.20)
project(nbflip VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Release optimisation, chosen by measurement (README.md, "Build flags": -O3 was not measurably
# faster); no -march: the binaries must run on any x86-64 the container lands on.
set(NBFLIP_RELEASE_OPT "-O2" CACHE STRING "optimisation flags of Release builds")
set(CMAKE_CXX_FLAGS_RELEASE "${NBFLIP_RELEASE_OPT} -DNDEBUG")

option(NBFLIP_BUILD_TESTS "Build the unit tests" ON)
option(NBFLIP_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
option(NBFLIP_BUILD_SERVER "Build the nbflipd daemon" ON)

include(cmake/Dependencies.cmake)
include(cmake/NbflipHelpers.cmake)

# The shipped data (builtin:bunny) is found relative to the executable, as installed:
# PREFIX/bin/nbflip reads PREFIX/share/nbflip. The build tree mirrors that layout (every binary
# sits one folder below it), so build-tree and installed binaries look in the same place.
include(GNUInstallDirs)
file(RELATIVE_PATH NBFLIP_DATA_DIR_FROM_BIN "/prefix/${CMAKE_INSTALL_BINDIR}"
     "/prefix/${CMAKE_INSTALL_DATADIR}/nbflip")
file(GLOB nbflip_data_files CONFIGURE_DEPENDS "${CMAKE_SOURCE_DIR}/data/*")
get_filename_component(nbflip_build_data_dir "${CMAKE_BINARY_DIR}/cli/${NBFLIP_DATA_DIR_FROM_BIN}"
                       ABSOLUTE)
foreach(f IN LISTS nbflip_data_files)
  get_filename_component(name "${f}" NAME)
  configure_file("${f}" "${nbflip_build_data_dir}/${name}" COPYONLY)
endforeach()
install(FILES ${nbflip_data_files} DESTINATION "${CMAKE_INSTALL_DATADIR}/nbflip")

add_subdirectory(solver)
add_subdirectory(cli)
if(NBFLIP_BUILD_SERVER AND EXISTS "${CMAKE_SOURCE_DIR}/server/CMakeLists.txt")
  add_subdirectory(server)
endif()

if(NBFLIP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(NBFLIP_BUILD_BENCHMARKS AND EXISTS "${CMAKE_SOURCE_DIR}/benchmarks/CMakeLists.txt")
  add_subdirectory(benchmarks)
endif()
