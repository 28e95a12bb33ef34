cmake_minimum_required(VERSION 3.20)
project(nbflip VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG")

option(NBFLIP_BUILD_TESTS "Build the unit tests" ON)
option(NBFLIP_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
option(NBFLIP_BUILD_SERVER "Build the nbflipd daemon" ON)

include(cmake/Dependencies.cmake)
include(cmake/NbflipHelpers.cmake)

# Where the shipped data (builtin:bunny) lives: in the build tree and after install.
set(NBFLIP_DATA_DIR "${CMAKE_SOURCE_DIR}/data")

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
