#!/usr/bin/env bash
# Installs the Debian 12 packages nbflip needs to build, test and run. Idempotent: when every
# package is already installed it changes nothing and does not touch the network.
set -euo pipefail

PACKAGES=(
  g++ make cmake ninja-build pkg-config
  libeigen3-dev libopenvdb-dev libboost-iostreams-dev libboost-dev libtbb-dev
  libcpp-httplib-dev nlohmann-json3-dev libhdf5-dev libsqlite3-dev libpng-dev libassimp-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev libplplot-dev plplot-driver-cairo
  python3 python3-h5py python3-openvdb python3-numpy libopenvdb-tools hdf5-tools curl
  # The PostgreSQL job store (nbflipd --store postgresql://...): libpq to build, and the server
  # the store's tests start in a temporary directory (tests/support/PgCluster.h).
  libpq-dev postgresql
  # The viewer tests (tests/outputs): ParaView reads the XDMF side files with pvpython (in
  # python3-paraview), Blender runs client_examples/blender_import.py headless. Measured on this
  # kind of machine (2 cores, load 3-6): paraview 3 min 40 s, python3-paraview 22 s, blender 1 min
  # 9 s after paraview (most libraries shared) -- about 5 minutes of CI's 90.
  paraview python3-paraview blender
  # The dashboard (web/): three.js for its 3D view, vendored into the install at build time; the
  # browser tests (tests/browser) drive Debian's Chromium headless through puppeteer-core (npm).
  libjs-three chromium
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages already installed"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
