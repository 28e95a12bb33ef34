#!/usr/bin/env bash
# make test-asan, after building BUILD with -DNBFLIP_SANITIZE=address,undefined: runs its suite
# with every sanitizer report fatal, then prints the reports and the tests left out.
# Usage: scripts/test-asan.sh BUILD JOBS
#
# Every process of the run writes its AddressSanitizer and LeakSanitizer reports to
# BUILD/sanitizer-reports/report.<pid> (log_path), not to stderr: the test binaries, and the
# nbflip and nbflipd children they start (job processes, nbflip compare's runs, daemons), whose
# stderr a test may send to a file it deletes, or to nobody, when it expects that child to fail
# anyway. UBSan's reports land there too (g++'s libubsan ignores log_path beside libasan, so
# every executable sets it itself: cmake/UbsanReportPath.cpp, checked by the test
# Sanitizers.UbsanReportsLandInTheirLogPath). Any report fails the run, even one from a child
# whose test passed. Tests labelled no-asan (tests/NoAsanTests.cmake says why each is) are left
# out and listed at the end.
set -uo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:?usage: scripts/test-asan.sh BUILD JOBS}
JOBS=${2:?usage: scripts/test-asan.sh BUILD JOBS}
case "$BUILD" in /*) ;; *) BUILD="$PWD/$BUILD" ;; esac
reports="$BUILD/sanitizer-reports"
rm -rf "$reports" && mkdir -p "$reports"

# Both carry the path: ASAN_OPTIONS's for libasan (and clang's single runtime), UBSAN_OPTIONS's
# for g++'s libubsan (cmake/UbsanReportPath.cpp applies it).
log="log_path=$reports/report"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}:$log"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1:abort_on_error=1}:$log"
# print_suppressions=0: a leak that fuzz/lsan.supp suppresses writes no report file.
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$PWD/fuzz/lsan.supp}:print_suppressions=0"

ctest --test-dir "$BUILD" --output-on-failure -j "$JOBS" -LE no-asan
status=$?

shopt -s nullglob
files=("$reports"/report.*)
if [ ${#files[@]} -gt 0 ]; then
  echo
  echo "sanitizer reports: ${#files[@]} (report.<pid>, in $reports)"
  for f in "${files[@]}"; do
    echo "=== ${f#"$reports"/}"
    cat "$f"
  done
  status=1
else
  echo "sanitizer reports: none"
fi
ctest --test-dir "$BUILD" -N -L no-asan |
  sed -n 's/^ *Test *#[0-9]*: /not run under ASan (label no-asan, tests\/NoAsanTests.cmake): /p'
exit $status
