#!/usr/bin/env bash
# Install seamtrack's Debian packages (idempotent), then configure and build.
# Usage: scripts/setup.sh [preset]   (default preset: release)
set -euo pipefail
cd "$(dirname "$0")/.."
preset=${1:-release}

pkgs=(cmake ninja-build g++ pkg-config
  libopencv-dev libeigen3-dev libmodbus-dev
  libaravis-dev libusb-1.0-0-dev aravis-tools aravis-tools-cli
  prometheus-cpp-dev libboost1.81-dev libboost-json1.81-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libyaml-cpp-dev libcli11-dev nlohmann-json3-dev libspdlog-dev
  python3 mbpoll python3-pymodbus python3-serial-asyncio prometheus
  python3-opencv python3-numpy
  chromium
  clang libclang-rt-14-dev clang-tidy clang-format util-linux
  # scripts/package.sh and its test: dpkg-shlibdeps (Depends), lintian, systemd-analyze
  dpkg-dev lintian systemd)

missing=()
for p in "${pkgs[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${#missing[@]} Debian packages: ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  $sudo_cmd apt-get update
  $sudo_cmd env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
    -o DPkg::Lock::Timeout=300 "${missing[@]}"
else
  echo "setup: all Debian packages present"
fi

cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" -j"$(nproc)"
