# nbflip_component(NAME [DEPS targets...]): a static library from solver/NAME/*.cpp.
# The solver library `nbflip_solver` is the union of its components; a component is a folder,
# so a test of one concept builds only what that concept needs.
set(NBFLIP_WARNINGS -Wall -Wextra -Wno-unknown-pragmas)

function(nbflip_component name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp")
  if(NOT sources)
    # A header-only component.
    add_library(nbflip_${name} INTERFACE)
    target_include_directories(nbflip_${name} INTERFACE "${CMAKE_SOURCE_DIR}")
    target_link_libraries(nbflip_${name} INTERFACE ${ARG_DEPS})
    return()
  endif()
  add_library(nbflip_${name} STATIC ${sources})
  target_include_directories(nbflip_${name} PUBLIC "${CMAKE_SOURCE_DIR}")
  target_compile_options(nbflip_${name} PRIVATE ${NBFLIP_WARNINGS})
  target_link_libraries(nbflip_${name} PUBLIC ${ARG_DEPS})
endfunction()

# nbflip_test(NAME SOURCES... LIBS targets...): one GoogleTest executable, discovered by ctest.
function(nbflip_test name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp")
  add_executable(test_${name} ${sources})
  target_compile_options(test_${name} PRIVATE ${NBFLIP_WARNINGS})
  target_link_libraries(test_${name} PRIVATE ${ARG_LIBS} GTest::gtest_main GTest::gmock)
  target_compile_definitions(test_${name} PRIVATE
    NBFLIP_SOURCE_DIR="${CMAKE_SOURCE_DIR}" NBFLIP_BINARY_DIR="${CMAKE_BINARY_DIR}")
  gtest_discover_tests(test_${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()
