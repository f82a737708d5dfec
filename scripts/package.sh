#!/usr/bin/env bash
# Build the Debian package seamtrack_<version>_amd64.deb (CPack DEB,
# packaging/debian.cmake): configures and builds the release preset in build/ if
# needed (an up-to-date build is only checked), then runs cpack.
# Usage: scripts/package.sh [OUTDIR]   (default: the repository's top folder)
# Install it on the plant PC: sudo apt install ./seamtrack_<version>_amd64.deb
# Needs cmake, ninja, g++ and the -dev packages (scripts/setup.sh) and dpkg-dev
# (dpkg-shlibdeps works out Depends).
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$top}
mkdir -p "$out"
out=$(cd "$out" && pwd)  # relative to where it was called from
cd "$top"

command -v dpkg-shlibdeps >/dev/null || {
  echo "package.sh: dpkg-shlibdeps not found: install dpkg-dev (scripts/setup.sh does)" >&2
  exit 1
}

[ -f build/CMakeCache.txt ] || cmake --preset release >/dev/null
# Only the packaged binaries (seamtrackd, seamtrack), not the tests and benches.
cmake --build build --target seamtrackd seamtrack -j"$(nproc)"

# cpack's staging tree (_CPack_Packages) in a scratch folder, the .deb in OUTDIR.
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
cpack --config build/CPackConfig.cmake -G DEB -B "$scratch" >"$scratch/cpack.log" 2>&1 || {
  cat "$scratch/cpack.log" >&2
  echo "package.sh: cpack failed" >&2
  exit 1
}
deb=$(find "$scratch" -maxdepth 1 -name 'seamtrack_*.deb' -print -quit)
[ -n "$deb" ] || { cat "$scratch/cpack.log" >&2; echo "package.sh: cpack made no .deb" >&2; exit 1; }
mv -f "$deb" "$out/"
echo "$out/$(basename "$deb")"
