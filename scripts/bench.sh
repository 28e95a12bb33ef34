#!/usr/bin/env bash
# Runs the Google Benchmark programs of a build (bench_phases, bench_frames, bench_pressure,
# bench_roofline when built) and prints one Markdown table of all their results and the roofline
# table (scripts/bench_table.py).
#   scripts/bench.sh BUILD_DIR [--quick] [--filter REGEX]
# --quick   64^3 only (about 3 minutes on 2 cores; the full run with 128^3 takes about 10)
# --filter  Google Benchmark's --benchmark_filter, applied to every program
# Writes out/bench/<program>.json (Google Benchmark's JSON) and out/bench/table.md.
set -euo pipefail

usage() {
  echo "usage: $0 BUILD_DIR [--quick] [--filter REGEX]" >&2
  exit 2
}

[ $# -ge 1 ] || usage
build=$1
shift
quick=0
filter=""
while [ $# -gt 0 ]; do
  case $1 in
    --quick) quick=1 ;;
    --filter)
      [ $# -ge 2 ] || usage
      filter=$2
      shift
      ;;
    *) usage ;;
  esac
  shift
done

root=$(cd "$(dirname "$0")/.." && pwd)
bin=$build/benchmarks
if [ ! -d "$bin" ]; then
  echo "$0: $bin does not exist (configure with -DNBFLIP_BUILD_BENCHMARKS=ON and build)" >&2
  exit 2
fi
out=$root/out/bench
mkdir -p "$out"
rm -f "$out"/*.json "$out/table.md"  # the table shows this run only

failed=0
run() {
  local program=$1
  shift
  if [ ! -x "$bin/$program" ]; then
    echo "== $program: not built, skipped" >&2
    return
  fi
  echo "== $program (load average: $(cut -d' ' -f1-3 /proc/loadavg))" >&2
  if ! "$bin/$program" --benchmark_out="$out/$program.json" --benchmark_out_format=json "$@"; then
    echo "== $program failed" >&2
    failed=1
  fi
}

# bench_phases and bench_frames choose their resolutions themselves; bench_pressure's names carry
# the cells per side as their first argument, so --quick selects them by name.
resolutions=()
[ $quick -eq 1 ] && resolutions=(--nbflip_resolutions=64)
filter_arg=()
[ -n "$filter" ] && filter_arg=(--benchmark_filter="$filter")
pressure_filter=("${filter_arg[@]}")
[ $quick -eq 1 ] && [ -z "$filter" ] && pressure_filter=(--benchmark_filter='/64(/|$)')

run bench_phases "${resolutions[@]}" "${filter_arg[@]}"
run bench_frames "${resolutions[@]}" "${filter_arg[@]}"
run bench_pressure "${pressure_filter[@]}"
run bench_roofline "${resolutions[@]}" "${filter_arg[@]}"

python3 "$root/scripts/bench_table.py" "$out" --write "$out/table.md"
exit $failed
