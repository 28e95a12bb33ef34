#!/usr/bin/env bash
# Submit a scene to nbflipd with curl, follow its events until it ends, download its last frame.
set -euo pipefail

usage() {
  cat <<'EOF'
usage: submit.sh [-s SERVER] [-t TOKEN] [-o OUTDIR] [-f FILE] SCENE.json
  -s SERVER  daemon URL (default $NBFLIP_SERVER or http://127.0.0.1:8080)
  -t TOKEN   bearer token (default $NBFLIP_TOKEN)
  -o OUTDIR  where the downloaded frame goes (default .)
  -f FILE    which frame file to download (default surface.vdb; also preview.png, surface.obj, ...)
Scenes with uploaded meshes need the Python client (nbflip_client.py) or curl -F scene=@... -F NAME=@FILE.
EOF
}

server="${NBFLIP_SERVER:-http://127.0.0.1:8080}"
token="${NBFLIP_TOKEN:-}"
out="."
file="surface.vdb"
while getopts "s:t:o:f:h" opt; do
  case "$opt" in
    s) server="$OPTARG" ;;
    t) token="$OPTARG" ;;
    o) out="$OPTARG" ;;
    f) file="$OPTARG" ;;
    h) usage; exit 0 ;;
    *) usage >&2; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
[ $# -eq 1 ] || { usage >&2; exit 2; }
scene="$1"
server="${server%/}"

auth=()
[ -n "$token" ] && auth=(-H "Authorization: Bearer $token")

# 1. Submit: 201 with a Location header naming the job.
headers=$(mktemp)
answer=$(mktemp)
trap 'rm -f "$headers" "$answer"' EXIT
status=$(curl -sS "${auth[@]}" -o "$answer" -D "$headers" -w '%{http_code}' \
  -H 'Content-Type: application/json' --data-binary "@$scene" "$server/v1/jobs") || {
  echo "submit.sh: cannot reach $server" >&2
  exit 1
}
if [ "$status" != 201 ] && [ "$status" != 200 ]; then
  echo "submit.sh: the server answered $status:" >&2
  cat "$answer" >&2
  echo >&2
  exit 2
fi
location=$(grep -i '^location:' "$headers" | tr -d '\r' | awk '{print $2}')
echo "submitted: $server$location" >&2

# 2. Follow the events until the stream closes at a terminal status.
curl -sS -N "${auth[@]}" "$server$location/events" | while IFS= read -r line; do
  case "$line" in
    "event: "*) kind="${line#event: }" ;;
    "data: "*) echo "$kind ${line#data: }" >&2 ;;
  esac
done

# 3. The final state; download the last frame's file.
job=$(curl -sS "${auth[@]}" "$server$location")
state=$(printf '%s' "$job" | grep -o '"status":"[a-z]*"' | head -1 | cut -d'"' -f4)
frame=$(printf '%s' "$job" | grep -o '"frame":[0-9]*' | head -1 | cut -d: -f2)
echo "job $location: $state (last frame ${frame:-none})" >&2
if [ -n "$frame" ]; then
  mkdir -p "$out"
  stem="${file%.*}"
  ext="${file##*.}"
  target=$(printf '%s/%s_%04d.%s' "$out" "$stem" "$frame" "$ext")
  curl -sS -f "${auth[@]}" -o "$target" "$server$location/frames/$frame/$file"
  echo "downloaded $target" >&2
fi
[ "$state" = succeeded ]
