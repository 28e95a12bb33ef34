#!/usr/bin/env bash
# The closing measurements of the PostgreSQL store (not part of ctest; loopback and a Unix socket
# only; a few minutes). Starts a throwaway PostgreSQL cluster (the recipe of tests/support/
# PgCluster.h), then prints:
#   1. claim latency and throughput: nbflip-store-bench, 1000 queued jobs, 3 nodes;
#   2. GET /v1/jobs/{id} p50/p99 under scripts/loadtest.py's load, SQLite and PostgreSQL;
#   3. death to takeover with the default lease: the daemon running a job killed -9, twice.
#     scripts/farm_measure.sh BUILD_DIR [claims,load,takeover]   (default: all three)
set -euo pipefail
BUILD=${1:?usage: farm_measure.sh BUILD_DIR [claims,load,takeover]}
STEPS=${2:-claims,load,takeover}
step() { [[ ",$STEPS," == *",$1,"* ]]; }
BIN=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -1)
WORK=$(mktemp -d /tmp/nbflip-measure-XXXXXX)
AS_PG=()
if [ "$(id -u)" -eq 0 ]; then chown postgres "$WORK"; AS_PG=(runuser -u postgres --); fi
PIDS=()
cleanup() {
  for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  "${AS_PG[@]}" "$BIN/pg_ctl" -D "$WORK/db" -m immediate stop >/dev/null 2>&1 || true
  rm -rf "$WORK"
}
trap cleanup EXIT
"${AS_PG[@]}" "$BIN/initdb" -N -D "$WORK/db" -A trust -U postgres >/dev/null
"${AS_PG[@]}" "$BIN/pg_ctl" -D "$WORK/db" -l "$WORK/pg.log" -w start \
  -o "-k $WORK -p 5432 -c listen_addresses='' -c max_connections=200" >/dev/null
db() { # a fresh database; prints its URL
  "$BIN/createdb" -h "$WORK" -p 5432 -U postgres "$1"
  echo "postgresql:///$1?host=$WORK&port=5432&user=postgres"
}
echo "# load: $(uptime)"
if step claims; then
echo "# 1. claims (nbflip-store-bench, 1000 jobs, 3 nodes)"
"$BUILD/benchmarks/nbflip-store-bench" "$(db claims)" --nodes 3 --jobs 1000 --data-dir "$WORK/bench"
fi
if step load; then
echo "# 2. GET /v1/jobs/{id} under load (scripts/loadtest.py --queued 1000 --streams 100 --requests 4000)"
for store in sqlite "$(db load)"; do
  /usr/bin/python3 "$(dirname "$0")/loadtest.py" "$BUILD" --queued 1000 --streams 100 \
    --requests 4000 --store "$store" |
    /usr/bin/python3 -c 'import json,sys; r=json.load(sys.stdin); print(json.dumps({k: r.get(k) for k in ("store","requests","request_errors","requests_per_second","latency_ms")}))'
done
fi
step takeover || exit 0
echo "# 3. death to takeover, default lease (10 s)"
URL=$(db takeover)
# Sets PORT. Not called in $(...): the daemon would hold the substitution's pipe open, and PIDS
# would be set in a subshell.
start_node() {
  "$BUILD/server/nbflipd" --listen 127.0.0.1:0 --data-dir "$WORK/data" --store "$URL" \
    --node-name "$1" --threads-per-job 1 >/dev/null 2>"$WORK/$1.log" &
  PIDS+=($!)
  for _ in $(seq 300); do
    PORT=$(grep -o '"port":[0-9]*' "$WORK/$1.log" | head -1 | cut -d: -f2 || true)
    [ -n "$PORT" ] && return
    sleep 0.1
  done
  echo "node $1 did not start" >&2; exit 1
}
declare -A PID_OF PORT_OF
start_node a
PID_OF[a]=${PIDS[-1]}
PORT_OF[a]=$PORT
SCENE='{"name":"long","domain":{"min":[0,0,0],"max":[1,1,1],"resolution":8},"time":{"duration":100,"fps":10},"fluids":[{"shape":"box","min":[0,0,0],"max":[0.5,0.5,1]}],"output":{"checkpoint_every":1}}'
ID=$(curl -fsS -X POST -H 'Content-Type: application/json' -d "$SCENE" "http://127.0.0.1:${PORT_OF[a]}/v1/jobs" |
  /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
node_of() { # the job's node as node $1 answers
  curl -fsS "http://127.0.0.1:${PORT_OF[$1]}/v1/jobs/$ID" |
    /usr/bin/python3 -c 'import json,sys; j=json.load(sys.stdin); print(j["node"] if j["status"]=="running" else "")'
}
until [ "$(node_of a)" = a ]; do sleep 0.1; done
RUNNER=a
# Two deaths in a row: each time a fresh idle node joins, the runner is killed -9, and the
# time until a survivor has claimed the job is printed. (Not three: the third interruption of a
# job fails it, the interruption cap of docs/ARCHITECTURE.md section 7.)
for TRIAL in 1 2; do
  start_node "n$TRIAL"
  PID_OF[n$TRIAL]=${PIDS[-1]}
  PORT_OF[n$TRIAL]=$PORT
  sleep 1
  kill -9 "${PID_OF[$RUNNER]}"
  T0=$(date +%s.%N)
  DEAD=$RUNNER
  unset "PORT_OF[$DEAD]"
  ASK=n$TRIAL
  NOW=""
  for _ in $(seq 1200); do
    NOW=$(node_of "$ASK" || true)
    [ -n "$NOW" ] && [ "$NOW" != "$DEAD" ] && break
    sleep 0.05
  done
  T1=$(date +%s.%N)
  [ -n "$NOW" ] && [ "$NOW" != "$DEAD" ] || { echo "no takeover within 60 s" >&2; exit 1; }
  echo "{\"trial\": $TRIAL, \"killed\": \"$DEAD\", \"taken_over_by\": \"$NOW\", \"death_to_takeover_seconds\": $(/usr/bin/python3 -c "print(round($T1 - $T0, 2))"), \"lease_seconds\": 10, \"load\": \"$(uptime | sed 's/.*load average: //')\"}"
  RUNNER=$NOW
done
