#!/bin/sh
# Installs the browser tests' pinned npm packages (package-lock.json, `npm ci`) into
# BUILD/browser-tests, once: a second run with the same lock file does nothing.
#   install.sh SOURCE_DIR DEST_DIR
set -eu
src="$1"
dest="$2"
if ! command -v npm >/dev/null 2>&1; then
  echo "SKIP: npm is not installed (the browser tests need node and npm)"
  exit 77
fi
mkdir -p "$dest"
if cmp -s "$src/package-lock.json" "$dest/package-lock.json" &&
   [ -f "$dest/node_modules/puppeteer-core/package.json" ]; then
  echo "browser test packages already installed"
  exit 0
fi
cp "$src/package.json" "$src/package-lock.json" "$dest/"
npm ci --no-audit --no-fund --prefix "$dest"
