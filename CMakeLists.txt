cmake_minimum_required(VERSION 3.20)
project(nbflip VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Release optimisation, chosen by measurement (README.md, "Build flags": -O3 is 6-18% faster on
# whole frames than -O2, with identical results); no -march: the binaries must run on any x86-64
# the container lands on.
set(NBFLIP_RELEASE_OPT "-O3" CACHE STRING "optimisation flags of Release builds")
set(CMAKE_CXX_FLAGS_RELEASE "${NBFLIP_RELEASE_OPT} -DNDEBUG")

option(NBFLIP_BUILD_TESTS "Build the unit tests" ON)
option(NBFLIP_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
option(NBFLIP_BUILD_SERVER "Build the nbflipd daemon" ON)
option(NBFLIP_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang only; make fuzz)" OFF)
# Sanitizers for every target of ours, e.g. "address,undefined" (make test-asan, make fuzz).
# Errors abort (no recovery), so a sanitizer report fails the test that triggered it.
set(NBFLIP_SANITIZE "" CACHE STRING "sanitizers to build with (-fsanitize=...), empty for none")
if(NBFLIP_SANITIZE)
  add_compile_options(-fsanitize=${NBFLIP_SANITIZE} -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=${NBFLIP_SANITIZE})
  # g++'s libubsan ignores log_path beside libasan: every executable sets it from UBSAN_OPTIONS
  # (the file says why), so make test-asan collects UBSan's reports as it does ASan's.
  if(NBFLIP_SANITIZE MATCHES "undefined" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    add_library(nbflip_ubsan_report_path OBJECT cmake/UbsanReportPath.cpp)
    link_libraries(nbflip_ubsan_report_path ${CMAKE_DL_LIBS})
  endif()
endif()
if(NBFLIP_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "NBFLIP_BUILD_FUZZERS needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # Coverage instrumentation in every library the targets link; fuzz/ links the libFuzzer main.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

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
  add_subdirectory(web)  # the dashboard nbflipd serves
endif()

if(NBFLIP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(NBFLIP_BUILD_BENCHMARKS AND EXISTS "${CMAKE_SOURCE_DIR}/benchmarks/CMakeLists.txt")
  add_subdirectory(benchmarks)
endif()
if(NBFLIP_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
