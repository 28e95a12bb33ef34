#!/usr/bin/env bash
# The closing measurements of the PostgreSQL store (not part of ctest; loopback and a Unix socket
# only; a few minutes). Starts a throwaway PostgreSQL cluster (the recipe of tests/support/
# PgCluster.h), then prints:
#   1. claim latency and throughput: nbflip-store-bench, 1000 queued jobs, 3 nodes;
#   2. GET /v1/jobs/{id} p50/p99 under scripts/loadtest.py's load, SQLite and PostgreSQL;
#   3. death to takeover with the default lease: two daemons, the one running a job killed -9.
#     scripts/farm_measure.sh BUILD_DIR
set -euo pipefail
BUILD=${1:?usage: farm_measure.sh BUILD_DIR}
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
echo "# 1. claims (nbflip-store-bench, 1000 jobs, 3 nodes)"
"$BUILD/benchmarks/nbflip-store-bench" "$(db claims)" --nodes 3 --jobs 1000 --data-dir "$WORK/bench"
echo "# 2. GET /v1/jobs/{id} under load (scripts/loadtest.py --queued 1000 --streams 100 --requests 4000)"
for store in sqlite "$(db load)"; do
  /usr/bin/python3 "$(dirname "$0")/loadtest.py" "$BUILD" --queued 1000 --streams 100 \
    --requests 4000 --store "$store" |
    /usr/bin/python3 -c 'import json,sys; r=json.load(sys.stdin); print(json.dumps({k: r.get(k) for k in ("store","requests","request_errors","requests_per_second","latency_ms")}))'
done
echo "# 3. death to takeover, default lease (10 s)"
URL=$(db takeover)
start_node() { # name -> port on stdout
  "$BUILD/server/nbflipd" --listen 127.0.0.1:0 --data-dir "$WORK/data" --store "$URL" \
    --node-name "$1" --threads-per-job 1 2>"$WORK/$1.log" &
  PIDS+=($!)
  for _ in $(seq 300); do
    port=$(grep -o '"port":[0-9]*' "$WORK/$1.log" | head -1 | cut -d: -f2 || true)
    [ -n "$port" ] && { echo "$port"; return; }
    sleep 0.1
  done
  echo "node $1 did not start" >&2; exit 1
}
PA=$(start_node a)
A_PID=${PIDS[-1]}
SCENE='{"name":"long","domain":{"min":[0,0,0],"max":[1,1,1],"resolution":8},"time":{"duration":100,"fps":10},"fluids":[{"shape":"box","min":[0,0,0],"max":[0.5,0.5,1]}],"output":{"checkpoint_every":1}}'
ID=$(curl -fsS -X POST -H 'Content-Type: application/json' -d "$SCENE" "http://127.0.0.1:$PA/v1/jobs" |
  /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
until curl -fsS "http://127.0.0.1:$PA/v1/jobs/$ID" | grep -q '"status":"running"'; do sleep 0.1; done
PB=$(start_node b)
sleep 1
kill -9 "$A_PID"
T0=$(date +%s.%N)
until curl -fsS "http://127.0.0.1:$PB/v1/jobs/$ID" | grep -q '"node":"b"'; do sleep 0.05; done
T1=$(date +%s.%N)
echo "{\"death_to_takeover_seconds\": $(/usr/bin/python3 -c "print(round($T1 - $T0, 2))"), \"lease_seconds\": 10}"
