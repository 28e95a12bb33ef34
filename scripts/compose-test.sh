#!/usr/bin/env bash
# Starts deploy/compose.yaml (PostgreSQL, two nbflipd nodes, one shared data volume) with
# podman-compose and checks it for real: both nodes healthy with the store reachable, a job
# submitted to node1 followed, listed and downloaded through node2 (the same bytes from both
# nodes), then the node running a second job is stopped and the other node finishes it from its
# checkpoint with the earlier frames unchanged. Tears the project down (volumes included) at the end.
# Needs root or sudo for the package install and debootstrap, like scripts/container-test.sh.
#   scripts/compose-test.sh                 # no registry: images built from a debootstrapped Debian
#   REGISTRY=1 scripts/compose-test.sh      # compose.yaml alone: public postgres and debian images
#   REBUILD=1 scripts/compose-test.sh       # rebuild the images even if they exist
#   KEEP=1 scripts/compose-test.sh          # leave the project running (podman-compose ... down later)
set -euo pipefail

cd "$(dirname "$0")/.."
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
work="var/compose-test"
mkdir -p "$work"
log() { echo "compose-test: $(date -u +%H:%M:%S) $*" >&2; }
fail() {
  log "FAILED: $*"
  exit 1
}

if ! command -v podman-compose >/dev/null || ! command -v debootstrap >/dev/null; then
  log "installing podman, podman-compose and debootstrap"
  $SUDO apt-get update -qq
  # dnsname: with the CNI network backend the nodes find "db" only through it.
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    podman podman-compose buildah fuse-overlayfs slirp4netns catatonit runc debootstrap \
    golang-github-containernetworking-plugin-dnsname >"$work/apt.log"
fi
podman=($SUDO podman)
files=(-f deploy/compose.yaml)
if [ -z "${REGISTRY:-}" ]; then
  files+=(-f deploy/compose.local.yaml)
  base="${NBFLIP_BASE_IMAGE:-localhost/debian:bookworm}"
  if [ "$base" = localhost/debian:bookworm ] && ! "${podman[@]}" image exists "$base"; then
    # The mirror apt already uses, so this works wherever apt-get does.
    mirror=$(apt-cache policy | awk '$3 == "bookworm/main" {print $2; exit}')
    mirror="${mirror:-http://deb.debian.org/debian}"
    log "debootstrap bookworm from $mirror"
    $SUDO rm -rf "$work/rootfs"
    $SUDO debootstrap --variant=minbase bookworm "$work/rootfs" "$mirror" >"$work/debootstrap.log"
    $SUDO tar -C "$work/rootfs" -c . | "${podman[@]}" import - "$base" >/dev/null
    $SUDO rm -rf "$work/rootfs"
  fi
fi
# runc: crun fails on rlimits and cgroups on such machines (docs/ARCHITECTURE.md section 9).
# --format docker keeps the images' HEALTHCHECK. RUN_TESTS=0: ctest runs outside the image.
export NBFLIP_TOKEN="compose-test-$$-$RANDOM$RANDOM" NBFLIP_DB_PASSWORD="db-$$-$RANDOM$RANDOM"
# -p: podman-compose 1.0.3 ignores compose.yaml's top-level name.
compose=($SUDO env NBFLIP_TOKEN="$NBFLIP_TOKEN" NBFLIP_DB_PASSWORD="$NBFLIP_DB_PASSWORD"
  NBFLIP_BASE_IMAGE="${NBFLIP_BASE_IMAGE:-localhost/debian:bookworm}"
  NBFLIP_RUN_TESTS="${NBFLIP_RUN_TESTS:-0}" podman-compose -p nbflip "${files[@]}"
  --podman-run-args=--runtime=runc --podman-build-args="--format docker --isolation chroot")

if [ -n "${REBUILD:-}" ] || ! "${podman[@]}" image exists localhost/nbflip:latest ||
  { [ -z "${REGISTRY:-}" ] && ! "${podman[@]}" image exists localhost/nbflip-postgres:15; }; then
  log "building the images (log: $work/build.log)"
  "${compose[@]}" build >"$work/build.log" 2>&1 || fail "image build, see $work/build.log"
fi

# down -t 60: time for running jobs to checkpoint (podman-compose ignores stop_grace_period);
# -v drops the volumes; podman-compose 1.0.3 leaves the network behind.
down() {
  "${compose[@]}" down -v -t 60 >"$work/down.log" 2>&1 || true
  "${podman[@]}" network rm nbflip_default >/dev/null 2>&1 || true
}
# A project left over from an interrupted run would keep the old volumes.
down
[ -z "${KEEP:-}" ] && trap down EXIT
log "starting the project"
"${compose[@]}" up -d >"$work/up.log" 2>&1 || fail "podman-compose up, see $work/up.log"

# podman-compose does not wait for depends_on's service_healthy, so a node may start before the
# database and exit; its restart policy brings it back. Wait for both nodes here.
for port in 8081 8082; do
  for _ in $(seq 1 120); do
    curl -fsS "http://127.0.0.1:$port/healthz" >"$work/healthz-$port.json" 2>/dev/null && break
    sleep 1
  done
  grep -q '"reachable":true' "$work/healthz-$port.json" 2>/dev/null ||
    fail "node on $port not healthy: $(cat "$work/healthz-$port.json" 2>/dev/null)"
  grep -q '"kind":"postgresql"' "$work/healthz-$port.json" || fail "node on $port: not on PostgreSQL"
  log "127.0.0.1:$port /healthz: $(cat "$work/healthz-$port.json")"
done
code=$(curl -s -o /dev/null -w '%{http_code}' http://127.0.0.1:8081/v1/jobs)
[ "$code" = 401 ] || fail "GET /v1/jobs without the token answered $code, not 401"

rm -rf "$work/out"
PODMAN="${podman[*]}" /usr/bin/python3 - "$work/out" <<'EOF' || fail "the checks through the nodes"
"""Job A: submitted to node1, followed, listed and downloaded through node2; node1 serves the
same bytes. Job B: the node running it is stopped; the other node finishes it."""
import hashlib, os, subprocess, sys, time
sys.path.insert(0, "client_examples")
from nbflip_client import Client, submit, follow, download

out = sys.argv[1]
token = os.environ["NBFLIP_TOKEN"]
node1 = Client("http://127.0.0.1:8081", token)
node2 = Client("http://127.0.0.1:8082", token)
scene = "client_examples/scenes/dam_break.json"
def log(text):
    print("compose-test: %s %s" % (time.strftime("%H:%M:%S", time.gmtime()), text), file=sys.stderr)
def digest(client, url):
    with client.request("GET", url) as r:
        return hashlib.sha256(r.read()).hexdigest()
def frame_digests(client, job_id):
    return {(f["frame"], name): digest(client, url)
            for f in client.json("GET", "/v1/jobs/%s/frames" % job_id)["frames"]
            for name, url in f["files"].items()}

job = submit(node1, scene, resolution=16, frames=5)
log("job A %s submitted to node1" % job["id"])
status = follow(node2, job, quiet=True)  # node2's event stream, wherever the job runs
record = node2.json("GET", "/v1/jobs/" + job["id"])
assert status == "succeeded", "job A ended %s: %s" % (status, record)
count = download(node2, job["id"], os.path.join(out, "a"), quiet=True)
assert os.path.getsize(os.path.join(out, "a", "surface_0005.vdb")) > 0
by_node2, by_node1 = frame_digests(node2, job["id"]), frame_digests(node1, job["id"])
assert by_node1 == by_node2 and len(by_node1) >= 6, "the nodes list different frames"
log("job A succeeded on %s (attempts %s); node2 listed and served %d files, node1 the same %d"
    % (record.get("node"), record.get("attempts"), count, len(by_node1)))

job = submit(node1, scene, resolution=24, frames=40)
job_id = job["id"]
log("job B %s submitted to node1" % job_id)
deadline = time.time() + 300
while True:
    record = node1.json("GET", "/v1/jobs/" + job_id)
    frames = node1.json("GET", "/v1/jobs/%s/frames" % job_id)["count"]
    # Past the first checkpoint (checkpoint_every 10) so the other node resumes, not restarts.
    if record["status"] == "running" and frames >= 13:
        break
    assert record["status"] in ("queued", "running"), "job B ended early: %s" % record
    assert time.time() < deadline, "job B did not reach frame 12: %s" % record
    time.sleep(0.5)
runner = record["node"]
before = frame_digests(node1, job_id)
survivor, survivor_name = (node2, "node2") if runner == "node1" else (node1, "node1")
log("job B running on %s at %d frames; stopping nbflip_%s_1" % (runner, frames, runner))
t0 = time.time()
subprocess.run(os.environ["PODMAN"].split() + ["stop", "-t", "60", "nbflip_%s_1" % runner], check=True,
               stdout=subprocess.DEVNULL)
while True:
    record = survivor.json("GET", "/v1/jobs/" + job_id)
    if record.get("node") == survivor_name and record["status"] == "running":
        break
    assert record["status"] in ("queued", "running"), "job B: %s" % record
    assert time.time() - t0 < 120, "no takeover: %s" % record
    time.sleep(0.2)
log("job B taken over by %s %.1f s after the stop (attempts %s)"
    % (survivor_name, time.time() - t0, record.get("attempts")))
status = follow(survivor, record, quiet=True)
record = survivor.json("GET", "/v1/jobs/" + job_id)
assert status == "succeeded", "job B ended %s: %s" % (status, record)
after = frame_digests(survivor, job_id)
changed = [k for k, v in before.items() if after.get(k) != v]
assert not changed, "frames changed by the takeover: %s" % changed[:5]
assert len(after) > len(before)
log("job B succeeded on %s (attempts %s); the %d files written before the stop are unchanged"
    % (record.get("node"), record.get("attempts"), len(before)))
EOF

"${podman[@]}" ps -a --filter label=io.podman.compose.project=nbflip \
  --format '{{.Names}} {{.Status}}' >&2
log "ok"
