#!/usr/bin/env bash
# Builds the nbflip image with podman (no registry needed: the base image is made locally with
# debootstrap), runs it, submits a small dam break, waits for success and downloads a frame.
# Needs root or sudo for the package install and debootstrap (see docs/ARCHITECTURE.md section 9).
# --format docker keeps the HEALTHCHECK (the OCI format drops it).
#   scripts/container-test.sh            # RUN_TESTS=0 skips ctest in the build stage
#   BASE_IMAGE=debian:bookworm-slim scripts/container-test.sh   # with a registry at hand
set -euo pipefail

cd "$(dirname "$0")/.."
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
image="${IMAGE:-localhost/nbflip:test}"
base="${BASE_IMAGE:-localhost/debian:bookworm}"
jobs="${JOBS:-2}"
work="var/container-test"
mkdir -p "$work"

log() { echo "container-test: $*" >&2; }

if ! command -v podman >/dev/null || ! command -v debootstrap >/dev/null; then
  log "installing podman and debootstrap"
  $SUDO apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    podman buildah fuse-overlayfs slirp4netns catatonit runc debootstrap >"$work/apt.log"
fi
podman=($SUDO podman)

if [ "$base" = localhost/debian:bookworm ] && ! "${podman[@]}" image exists "$base"; then
  # The mirror apt already uses, so this works wherever apt-get does.
  mirror=$(apt-cache policy | awk '$3 == "bookworm/main" {print $2; exit}')
  mirror="${mirror:-http://deb.debian.org/debian}"
  rootfs="$work/rootfs"
  log "debootstrap bookworm from $mirror"
  $SUDO rm -rf "$rootfs"
  $SUDO debootstrap --variant=minbase bookworm "$rootfs" "$mirror" >"$work/debootstrap.log"
  $SUDO tar -C "$rootfs" -c . | "${podman[@]}" import - "$base"
  $SUDO rm -rf "$rootfs"
fi

log "building $image from $base (JOBS=$jobs, RUN_TESTS=${RUN_TESTS:-1})"
"${podman[@]}" build --format docker --isolation chroot --build-arg BASE_IMAGE="$base" --build-arg JOBS="$jobs" \
  --build-arg RUN_TESTS="${RUN_TESTS:-1}" -t "$image" . 2>&1 | tee "$work/build.log" | tail -5

# Without a token the image's default (0.0.0.0 inside the container) must refuse to start.
log "checking that the image refuses to serve 0.0.0.0 without a token"
if refusal=$("${podman[@]}" --runtime runc run --rm --ulimit nofile=1024:1024 "$image" 2>&1); then
  log "FAILED: the container started without a token"
  exit 1
fi
grep -q "refusing to listen on 0.0.0.0" <<<"$refusal" || { log "FAILED: $refusal"; exit 1; }

port="${PORT:-18080}"
name="nbflip-container-test-$$"
# nbflip_client.py reads the token from NBFLIP_TOKEN too.
export NBFLIP_TOKEN="container-test-$$-$RANDOM$RANDOM"
log "starting $name on 127.0.0.1:$port"
"${podman[@]}" --runtime runc run -d --rm --name "$name" --ulimit nofile=1024:1024 \
  --ulimit nproc=1024:1024 -e NBFLIP_TOKEN="$NBFLIP_TOKEN" -p "127.0.0.1:$port:8080" "$image" >/dev/null
cleanup() { "${podman[@]}" --runtime runc stop -t 30 "$name" >/dev/null 2>&1 || true; }
trap cleanup EXIT

for _ in $(seq 1 100); do
  curl -fsS "http://127.0.0.1:$port/healthz" >/dev/null 2>&1 && break
  sleep 0.2
done
curl -fsS "http://127.0.0.1:$port/healthz" >&2
echo >&2

out="$work/out"
rm -rf "$out"
python3 client_examples/nbflip_client.py client_examples/scenes/dam_break.json \
  --server "http://127.0.0.1:$port" --resolution 16 --frames 5 --out "$out"
test -s "$out/surface_0005.vdb"
log "downloaded $(ls "$out" | wc -l) files; $out/surface_0005.vdb is $(stat -c %s "$out/surface_0005.vdb") bytes"
"${podman[@]}" --runtime runc logs "$name" 2>&1 | grep -c '"msg":"http"' | xargs -I{} echo "container-test: {} requests logged" >&2
cleanup
trap - EXIT
log "ok"
