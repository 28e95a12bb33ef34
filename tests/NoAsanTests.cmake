# Run by ctest after the discovered GoogleTest tests are defined (TEST_INCLUDE_FILES, see
# tests/CMakeLists.txt): the tests that cannot run in a sanitizer build get the label no-asan,
# which make test-asan leaves out and lists. Each has a reason of its own; keep this list short
# and never use it to hide a sanitizer report.
set(_no_asan
    # The job's address-space limit (RLIMIT_AS) is what it tests, and an ASan build runs its
    # jobs without one: ASan reserves ~20 TB of shadow address space at start, and its operator
    # new aborts instead of throwing std::bad_alloc (server/JobProcess.cpp).
    JobIsolation.AJobOverItsMemoryLimitFailsWithOutOfMemory)
set_tests_properties(${_no_asan} PROPERTIES LABELS no-asan)
