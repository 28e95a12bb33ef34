#!/usr/bin/env bash
# Starts deploy/compose.yaml (PostgreSQL, two nbflipd nodes, one shared data volume) with
# podman-compose and checks it for real: both nodes healthy with the store reachable, a job
# submitted to node1 followed, listed and downloaded through node2 (the same bytes from both
# nodes); the node running a second job is killed (kill -9) and the one running a third job is
# stopped, and each time the other node finishes the job from its checkpoint with the earlier
# frames unchanged; then deploy/kubernetes/ is played as a third node.
# Tears everything down (volumes included) at the end.
# Needs root or sudo for the package install and debootstrap, like scripts/container-test.sh.
#   scripts/compose-test.sh                 # no registry: images built from a debootstrapped Debian
#   REGISTRY=1 scripts/compose-test.sh      # compose.yaml alone: public postgres and debian images
#   REBUILD=1 scripts/compose-test.sh       # rebuild the images even if they exist
#   KEEP=1 scripts/compose-test.sh          # leave the project running (podman-compose ... down later)
#   NO_KUBE=1 scripts/compose-test.sh       # skip the podman kube play step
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

if ! command -v podman-compose >/dev/null || ! command -v debootstrap >/dev/null ||
  [ ! -x /usr/lib/cni/dnsname ]; then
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
# runc: crun fails on rlimits and cgroups in containers like this machine (and runc itself needs
# the explicit ulimits compose.local.yaml sets). --format docker keeps the images' HEALTHCHECK.
# RUN_TESTS=0: ctest runs outside the image.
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
same bytes. Jobs B and C: the node running them is killed, then stopped (takeover)."""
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

def takeover(label, signal):
    """Submits a job to node1, waits until it is past its first checkpoint, then stops (SIGTERM:
    it checkpoints and requeues) or kills (SIGKILL: its lease lapses) the node running it. Either
    way the node stays down (restart policies skip containers stopped or killed by hand), so the
    other node must finish the job. Frames written before must not change. Returns the node."""
    job = submit(node1, scene, resolution=24, frames=40)
    job_id = job["id"]
    deadline = time.time() + 300
    while True:
        record = node1.json("GET", "/v1/jobs/" + job_id)
        frames = node1.json("GET", "/v1/jobs/%s/frames" % job_id)["count"]
        # Past the first checkpoint (checkpoint_every 10) so the job resumes, not restarts.
        if record["status"] == "running" and frames >= 13:
            break
        assert record["status"] in ("queued", "running"), "job %s ended early: %s" % (label, record)
        assert time.time() < deadline, "job %s did not reach frame 12: %s" % (label, record)
        time.sleep(0.5)
    runner, attempts = record["node"], record["attempts"]
    before = frame_digests(node1, job_id)
    others = {"node1": [node2], "node2": [node1]}[runner]
    action = ["stop", "-t", "60"] if signal == "TERM" else ["kill", "-s", "KILL"]
    log("job %s %s on %s at %d frames: podman %s nbflip_%s_1"
        % (label, job_id, runner, frames, action[0], runner))
    t0 = time.time()
    subprocess.run(os.environ["PODMAN"].split() + action + ["nbflip_%s_1" % runner], check=True,
                   stdout=subprocess.DEVNULL)
    (watcher,) = others
    while True:
        record = watcher.json("GET", "/v1/jobs/" + job_id)
        if record["attempts"] > attempts and record["status"] in ("running", "succeeded"):
            break
        assert record["status"] in ("queued", "running"), "job %s: %s" % (label, record)
        assert time.time() - t0 < 120, "no takeover: %s" % record
        time.sleep(0.2)
    assert record["node"] != runner, "job %s went back to %s" % (label, runner)
    log("job %s claimed by %s %.1f s after the %s (attempts %d)"
        % (label, record["node"], time.time() - t0, action[0], record["attempts"]))
    follower = watcher
    status = follow(follower, record, quiet=True)
    record = follower.json("GET", "/v1/jobs/" + job_id)
    assert status == "succeeded", "job %s ended %s: %s" % (label, status, record)
    after = frame_digests(follower, job_id)
    changed = [k for k, v in before.items() if after.get(k) != v]
    assert not changed, "frames changed by the takeover: %s" % changed[:5]
    assert len(after) > len(before)
    log("job %s succeeded on %s (attempts %s); the %d files written before are unchanged"
        % (label, record.get("node"), record.get("attempts"), len(before)))
    return runner

killed = takeover("B", "KILL")
subprocess.run(os.environ["PODMAN"].split() + ["start", "nbflip_%s_1" % killed], check=True,
               stdout=subprocess.DEVNULL)
for _ in range(120):
    try:
        if {"node1": node1, "node2": node2}[killed].json("GET", "/healthz")["status"] == "ok":
            break
    except Exception:
        pass
    time.sleep(0.5)
else:
    raise AssertionError("%s did not come back after podman start" % killed)
log("%s started again" % killed)
takeover("C", "TERM")
EOF

# deploy/kubernetes/ with podman kube play, as a third node of the same farm. Podman 4.3 differs
# from Kubernetes in four ways that the rendered copy works around: it does not expand $(POD_NAME)
# in args, it publishes every containerPort on the host (0.0.0.0, one port for all replicas), its
# secretKeyRef reads a podman secret holding a JSON map of base64 values, and the claim must be
# the compose project's data volume for the node to share the farm's files. Everything else
# (image, env from the Secret's keys, mount path, security context, probes) is played as written.
kube="$work/kube"
kube_down() {
  if [ -f "$kube/play.yaml" ]; then
    "${podman[@]}" kube play --down "$kube/play.yaml" >/dev/null 2>&1 || true
  fi
  "${podman[@]}" secret rm nbflip >/dev/null 2>&1 || true
  "${podman[@]}" volume rm nbflip-data >/dev/null 2>&1 || true
}
if [ -z "${NO_KUBE:-}" ]; then
  [ -z "${KEEP:-}" ] && trap 'kube_down; down' EXIT
  rm -rf "$kube" && mkdir -p "$kube"
  kube_down
  /usr/bin/python3 - "$kube" <<'EOF' || fail "rendering deploy/kubernetes"
import base64, json, os, sys, yaml
out = sys.argv[1]
docs = {}
for name in ("secret", "pvc", "deployment"):
    with open("deploy/kubernetes/%s.yaml" % name) as f:
        docs[name] = yaml.safe_load(f)
values = dict(docs["secret"]["stringData"])
assert set(values) == {"token", "store-url"}, values
values["token"] = os.environ["NBFLIP_TOKEN"]
values["store-url"] = "postgresql://nbflip:%s@db:5432/nbflip" % os.environ["NBFLIP_DB_PASSWORD"]
with open(os.path.join(out, "secret.json"), "w") as f:
    json.dump({k: base64.b64encode(v.encode()).decode() for k, v in values.items()}, f)
dep = docs["deployment"]
dep["spec"]["replicas"] = 1
pod = dep["spec"]["template"]["spec"]
(container,) = pod["containers"]
container["args"] = ["nbflip-kube-1" if a == "$(POD_NAME)" else a for a in container["args"]]
(port,) = container["ports"]
port.update(hostIP="127.0.0.1", hostPort=8083)
(volume,) = pod["volumes"]
assert volume["persistentVolumeClaim"]["claimName"] == docs["pvc"]["metadata"]["name"]
volume["persistentVolumeClaim"]["claimName"] = "nbflip_data"
with open(os.path.join(out, "play.yaml"), "w") as f:
    yaml.safe_dump_all([docs["pvc"], dep], f)
EOF
  "${podman[@]}" secret create nbflip "$kube/secret.json" >/dev/null
  rm -f "$kube/secret.json"
  printf '[containers]\ndefault_ulimits = ["nofile=1024:1024", "nproc=1024:1024"]\n' \
    >"$kube/containers.conf"
  log "podman kube play deploy/kubernetes (pvc.yaml, deployment.yaml, the Secret's keys)"
  $SUDO env CONTAINERS_CONF="$PWD/$kube/containers.conf" podman --runtime runc kube play \
    --network nbflip_default "$kube/play.yaml" >"$kube/play.log" 2>&1 ||
    fail "podman kube play, see $kube/play.log"
  "${podman[@]}" volume exists nbflip-data || fail "pvc.yaml made no volume"
  for _ in $(seq 1 60); do
    curl -fsS http://127.0.0.1:8083/healthz >"$kube/healthz.json" 2>/dev/null && break
    sleep 1
  done
  grep -q '"kind":"postgresql","reachable":true' "$kube/healthz.json" 2>/dev/null ||
    fail "the kube node is not healthy: $(cat "$kube/healthz.json" 2>/dev/null)"
  code=$(curl -s -o /dev/null -w '%{http_code}' http://127.0.0.1:8083/v1/jobs)
  [ "$code" = 401 ] || fail "the kube node answered $code without the token, not 401"
  /usr/bin/python3 - <<'EOF' || fail "the kube node's view of the farm"
import hashlib, os, sys
sys.path.insert(0, "client_examples")
from nbflip_client import Client
token = os.environ["NBFLIP_TOKEN"]
kube = Client("http://127.0.0.1:8083", token)
# The compose node still running (the last takeover stopped the other one).
peer = None
for port in (8081, 8082):
    try:
        Client("http://127.0.0.1:%d" % port, token).json("GET", "/healthz")
        peer = Client("http://127.0.0.1:%d" % port, token)
    except Exception:
        pass
jobs = kube.json("GET", "/v1/jobs")["jobs"]
assert len(jobs) == 3 and all(j["status"] == "succeeded" for j in jobs), jobs
job = jobs[0]["id"]
frames = kube.json("GET", "/v1/jobs/%s/frames" % job)["frames"]
url = sorted(frames[-1]["files"].values())[0]
def digest(client):
    with client.request("GET", url) as r:
        return hashlib.sha256(r.read()).hexdigest()
assert digest(kube) == digest(peer), url
print("compose-test: the kube node lists the 3 jobs and serves %s as %s does" % (url, peer.server),
      file=sys.stderr)
EOF
  "${podman[@]}" pod ps --format '{{.Name}} {{.Status}}' >&2
fi

"${podman[@]}" ps -a --format '{{.Names}} {{.Status}}' >&2
log "ok"
