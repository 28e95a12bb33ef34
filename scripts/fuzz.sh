#!/usr/bin/env bash
# make fuzz: runs every libFuzzer target of BUILD (fuzz_<name>, built by the Makefile) for SECONDS
# each, one process at a time (the machine is shared), then prints one summary line per target.
# Usage: scripts/fuzz.sh BUILD SECONDS [NAME...]   (default: every target of fuzz/FuzzTargets.cmake)
# Work corpora grow in BUILD/fuzz-corpus/<name> (the checked-in seeds in fuzz/corpus/<name> are
# read, never written); crashes, timeouts and OOMs land in BUILD/fuzz-artifacts/<name>/, logs in
# BUILD/fuzz-logs/<name>.log. Exit status 1 when any target found something.
set -uo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:?usage: scripts/fuzz.sh BUILD SECONDS [NAME...]}
SECONDS_EACH=${2:?usage: scripts/fuzz.sh BUILD SECONDS [NAME...]}
shift 2
if [ $# -gt 0 ]; then
  TARGETS=("$@")
else
  read -r -a TARGETS <<<"$(sed -n '/^set(NBFLIP_FUZZ_TARGETS/,/)/p' fuzz/FuzzTargets.cmake |
    tr -d '()' | sed 's/set NBFLIP_FUZZ_TARGETS//' | tr '\n' ' ')"
fi

dict_for() {
  case "$1" in
    mesh_upload | mesh_reader) echo fuzz/mesh.dict ;;
    *) [ -f "fuzz/$1.dict" ] && echo "fuzz/$1.dict" ;;
  esac
}

found=0
summary=()
for name in "${TARGETS[@]}"; do
  bin="$BUILD/fuzz/fuzz_$name"
  if [ ! -x "$bin" ]; then
    echo "fuzz: $bin is missing (make fuzz builds it)" >&2
    exit 2
  fi
  corpus="$BUILD/fuzz-corpus/$name" artifacts="$BUILD/fuzz-artifacts/$name/" log="$BUILD/fuzz-logs/$name.log"
  mkdir -p "$corpus" "$artifacts" "$(dirname "$log")"
  dict=$(dict_for "$name")
  args=(-max_total_time="$SECONDS_EACH" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024
    -print_final_stats=1 -artifact_prefix="$artifacts")
  [ -n "$dict" ] && args+=(-dict="$dict")
  # FUZZ_FLAGS: more libFuzzer flags, e.g. "-fork=1 -ignore_timeouts=1 -ignore_crashes=1" to go
  # on past known findings (fork mode still runs one fuzzing process at a time).
  read -r -a extra <<<"${FUZZ_FLAGS:-}"
  args+=("${extra[@]}")
  echo "fuzz: $name for ${SECONDS_EACH}s (log $log)"
  before=$(find "$artifacts" -type f | wc -l)
  start=$(date +%s)
  # Sanitizer reports abort at once and name their source lines.
  ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1} \
    UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1} \
    LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/fuzz/lsan.supp} \
    "$bin" "${args[@]}" "$corpus" "fuzz/corpus/$name" >"$log" 2>&1
  rc=$?
  elapsed=$(($(date +%s) - start))
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  last=$(grep -E '^#[0-9]+' "$log" | tail -1)
  # Fork mode prints no final stats; its status lines start with the total executions.
  [ -z "$execs" ] && execs=$(sed -n 's/^#\([0-9]*\).*/\1/p' <<<"$last")
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  units=$(find "$corpus" -type f | wc -l)
  new=$(($(find "$artifacts" -type f | wc -l) - before))
  result="ok"
  if [ "$rc" -ne 0 ] || [ "$new" -gt 0 ]; then
    result="FOUND: $(grep -m1 -E 'ERROR: |SUMMARY: |fuzz property violated|deadly signal|out-of-memory|timeout' "$log" | cut -c1-120)"
    found=1
  fi
  summary+=("$(printf '%-18s %5ss %10s execs  cov %-6s ft %-6s corpus %-5s %s' "$name" "$elapsed" "${execs:-?}" "${cov:-?}" "${ft:-?}" "$units" "$result")")
done

echo
echo "fuzz summary (FUZZ_SECONDS=$SECONDS_EACH; artifacts in $BUILD/fuzz-artifacts/):"
printf '%s\n' "${summary[@]}"
uptime
exit $found
