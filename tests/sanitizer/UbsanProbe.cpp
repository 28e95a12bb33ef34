// Undefined behaviour on purpose (a signed overflow), for make test-asan's check that UBSan's
// reports reach their log_path (tests/sanitizer/UbsanLogPathTest.cmake).
#include <climits>

int main(int argc, char**) {
  volatile int largest = INT_MAX;
  const int overflowed = largest + argc;  // argc >= 1: INT_MAX + 1
  return overflowed == 0 ? 1 : 0;
}
