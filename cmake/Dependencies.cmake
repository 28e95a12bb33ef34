# All third-party packages come from Debian 12; see scripts/setup.sh and docs/ARCHITECTURE.md section 9.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
list(APPEND CMAKE_MODULE_PATH "/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB")
find_package(OpenVDB REQUIRED)
# FindOpenVDB switches this on in our scope; every library of ours is static on purpose.
set(BUILD_SHARED_LIBS OFF)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(PNG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
# nbflipd's HTTP transport (server/HttpServer.cpp); header-only parts of Boost 1.74.
find_package(Boost 1.74 REQUIRED)
# The tests' and the tools' HTTP client.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# The compare report's plots; drawn by the pngcairo device of plplot-driver-cairo at run time.
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)
if(NBFLIP_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(NBFLIP_BUILD_BENCHMARKS)
  find_package(benchmark QUIET)
  if(NOT benchmark_FOUND)
    set(NBFLIP_BUILD_BENCHMARKS OFF)
  endif()
endif()
