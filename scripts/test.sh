#!/usr/bin/env bash
# Set up, build and run every test (the README's test command; CI runs this).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh release
ctest --preset release -j"$(nproc)" --timeout 600
