# One GoogleTest executable per tested concept folder (tests/<name>/*.cpp), discovered by ctest.
macro(nbflip_test_if_present name)
  file(GLOB _present CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp")
  if(_present)
    nbflip_test(${name} ${ARGN})
  endif()
endmacro()

nbflip_test_if_present(grid LIBS nbflip_grid)
nbflip_test_if_present(scene LIBS nbflip_scene)
nbflip_test_if_present(shapes LIBS nbflip_shapes)
nbflip_test_if_present(pressure LIBS nbflip_pressure)
nbflip_test_if_present(levelset LIBS nbflip_levelset)
nbflip_test_if_present(transfer LIBS nbflip_transfer)
nbflip_test_if_present(io LIBS nbflip_io)
nbflip_test_if_present(sim LIBS nbflip_solver)
nbflip_test_if_present(solver LIBS nbflip_solver)
# Counts a substep's heap allocations by replacing operator new: a binary of its own.
nbflip_test_if_present(allocation LIBS nbflip_solver)
nbflip_test_if_present(cli LIBS nbflip_solver)
# Simulated runs read back by the tools users open them with (mesh checks, ParaView, Blender).
nbflip_test_if_present(outputs LIBS nbflip_solver)
if(TARGET test_cli)
  add_dependencies(test_cli nbflip)
  target_link_libraries(test_cli PRIVATE PNG::PNG)  # CompareTest decodes the report's plots
endif()
if(TARGET nbflip_server)
  nbflip_test_if_present(server LIBS nbflip_server PkgConfig::HTTPLIB)
  # Several nbflipd processes on one PostgreSQL store (tests/farm).
  nbflip_test_if_present(farm LIBS nbflip_server PkgConfig::HTTPLIB)
  if(TARGET test_farm)
    add_dependencies(test_farm nbflipd)
  endif()
endif()
# The fuzz targets' entry points over their regression inputs and seeds (fuzz/, make fuzz).
add_subdirectory(regression)
# scripts/bench_table.py, the benchmark table of scripts/bench.sh (Python's standard library only).
add_test(NAME BenchTable.SkipsTheEmptyResultsOfAFilterAndTablesTheRest
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/scripts/bench_table_test.py)
if(TARGET nbflipd)
  add_subdirectory(contract)
  add_subdirectory(browser)
endif()
if(TARGET nbflip AND TARGET nbflipd)
  add_test(NAME Install.InstalledBinariesFindTheShippedData
           COMMAND "${CMAKE_COMMAND}" -DBUILD=${CMAKE_BINARY_DIR}
                   -DPREFIX=${CMAKE_BINARY_DIR}/install-test
                   -P "${CMAKE_CURRENT_SOURCE_DIR}/install/InstallTest.cmake")
endif()
# make test-asan's own check (g++ only, CMakeLists.txt): a UBSan report lands in its log_path.
if(TARGET nbflip_ubsan_report_path)
  add_executable(ubsan_probe sanitizer/UbsanProbe.cpp)
  add_test(NAME Sanitizers.UbsanReportsLandInTheirLogPath
           COMMAND "${CMAKE_COMMAND}" -DPROBE=$<TARGET_FILE:ubsan_probe>
                   -DDIR=${CMAKE_CURRENT_BINARY_DIR}/ubsan-probe-reports
                   -P "${CMAKE_CURRENT_SOURCE_DIR}/sanitizer/UbsanLogPathTest.cmake")
endif()
# After every gtest_discover_tests above: labels discovered tests no-asan (make test-asan).
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES
             "${CMAKE_CURRENT_SOURCE_DIR}/NoAsanTests.cmake")
