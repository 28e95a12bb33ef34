# nbflipd: the REST daemon. Everything but main.cpp is the library nbflip_server, so the tests
# drive a real daemon in-process on an ephemeral loopback port.
find_package(OpenSSL REQUIRED)
# libpq (libpq-dev) for the PostgreSQL job store; Debian ships a pkg-config file, not a CMake one.
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)

file(GLOB server_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
list(REMOVE_ITEM server_sources "${CMAKE_CURRENT_SOURCE_DIR}/main.cpp")
add_library(nbflip_server STATIC ${server_sources})
target_include_directories(nbflip_server PUBLIC "${CMAKE_SOURCE_DIR}")
target_compile_options(nbflip_server PRIVATE ${NBFLIP_WARNINGS})
# The dashboard's files (web/CMakeLists.txt) sit in share/nbflip/web, found from the executable.
target_compile_definitions(nbflip_server PRIVATE
                           NBFLIP_WEB_DIR_FROM_BIN="${NBFLIP_DATA_DIR_FROM_BIN}/web")
# g++ 12 with -fsanitize=address warns that std::regex's own NFA states (libstdc++'s
# regex_automaton.h, instantiated by the route patterns) "may be used uninitialized": a false
# positive of g++ 12 inside libstdc++ (widely reported for its std::regex), not our code.
if(NBFLIP_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(HttpApi.cpp PROPERTIES COMPILE_OPTIONS -Wno-maybe-uninitialized)
endif()
target_link_libraries(nbflip_server PUBLIC nbflip_solver Boost::headers SQLite::SQLite3
                      PkgConfig::LIBPQ OpenSSL::Crypto nlohmann_json::nlohmann_json TBB::tbb Threads::Threads)

add_executable(nbflipd main.cpp)
target_compile_options(nbflipd PRIVATE ${NBFLIP_WARNINGS})
target_link_libraries(nbflipd PRIVATE nbflip_server)
install(TARGETS nbflipd RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")

# The restart tests run nbflipd as a child process, so test_server needs it built. tests/ is
# added after this folder: make the link once the top-level directory is fully processed.
function(nbflip_server_test_needs_daemon)
  if(TARGET test_server)
    add_dependencies(test_server nbflipd)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL nbflip_server_test_needs_daemon)
