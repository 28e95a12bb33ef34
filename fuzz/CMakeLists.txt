# libFuzzer executables fuzz_<name> (make fuzz; needs clang, NBFLIP_BUILD_FUZZERS=ON and
# NBFLIP_SANITIZE=address,undefined: see the top-level CMakeLists.txt). `fuzzers` builds them all.
include("${CMAKE_CURRENT_SOURCE_DIR}/FuzzTargets.cmake")
add_custom_target(fuzzers)
foreach(name IN LISTS NBFLIP_FUZZ_TARGETS)
  add_executable(fuzz_${name})
  nbflip_fuzz_entry_point(fuzz_${name} ${name})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzzers fuzz_${name})
endforeach()
