#!/usr/bin/env bash
# The daemon end to end: start nbflipd on a fresh data dir under ./var/ on an ephemeral loopback
# port, print the dashboard's URL, submit the example dam break with the Python client (progress
# bar on stderr), download every frame into out/dam_break, stop the daemon with SIGTERM. Builds
# nothing.
#   scripts/demo.sh BUILD_DIR [extra nbflip_client.py options, e.g. --resolution 32 --frames 30]
set -euo pipefail

if [ $# -lt 1 ] || [ "$1" = "-h" ] || [ "$1" = "--help" ]; then
  sed -n '2,6p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
build="$1"
shift
root="$(cd "$(dirname "$0")/.." && pwd)"
daemon="$build/server/nbflipd"
[ -x "$daemon" ] || { echo "demo.sh: $daemon not found; build first (make build)" >&2; exit 2; }

data="var/demo-$(date +%Y%m%d-%H%M%S)-$$"
mkdir -p "$data"
log="$data/nbflipd.log"
"$daemon" --listen 127.0.0.1:0 --data-dir "$data" 2>"$log" &
pid=$!
stop() {
  if kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid"
    wait "$pid" || true
  fi
}
trap stop EXIT

# The startup log line names the bound port.
port=""
for _ in $(seq 1 200); do
  port=$(grep -m1 '"msg":"listening"' "$log" 2>/dev/null | grep -o '"port":[0-9]*' | cut -d: -f2 || true)
  [ -n "$port" ] && break
  kill -0 "$pid" 2>/dev/null || { cat "$log" >&2; echo "demo.sh: nbflipd exited" >&2; exit 1; }
  sleep 0.05
done
[ -n "$port" ] || { echo "demo.sh: nbflipd did not start (see $log)" >&2; exit 1; }
echo "demo: nbflipd on 127.0.0.1:$port, data in $data, log in $log" >&2
echo "demo: dashboard at http://127.0.0.1:$port/ (open it to watch the job; it closes with the demo)" >&2

status=0
python3 "$root/client_examples/nbflip_client.py" "$root/client_examples/scenes/dam_break.json" \
  --server "http://127.0.0.1:$port" --out out/dam_break "$@" || status=$?

trap - EXIT
kill -TERM "$pid"
wait "$pid" || { echo "demo.sh: nbflipd did not stop cleanly" >&2; exit 1; }
[ "$status" -eq 0 ] && echo "demo: results in out/dam_break" >&2
exit "$status"
