#!/usr/bin/env bash
# The README's test command (CI runs exactly this): install the Debian
# packages, build, and run every test --
#   1. release build: unit, integration and accuracy tests, then the 3-minute soak alone (ctest);
#   2. the fuzz targets (clang + libFuzzer, FUZZ_RUNS inputs each);
#   3. unit + integration under ASan+UBSan, then under TSan; any report fails.
# `scripts/test.sh --quick` stops after stage 1.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
[ "${1:-}" = "--quick" ] && quick=1

t0=$(date +%s)
stamp() { echo "test.sh: $1 done at +$(( $(date +%s) - t0 )) s"; }

scripts/setup.sh release
stamp "setup and release build"
ctest --preset release -j"$(nproc)" --timeout 600 -LE soak
stamp "release tests (unit, integration, accuracy)"
# The soak alone: its 100 ms heartbeat bound is about the service, not about
# whatever else the machine runs.
ctest --preset release --timeout 600 -L soak
stamp "soak"
[ "$quick" = 1 ] && exit 0

scripts/fuzz.sh
stamp "fuzzing"
scripts/sanitize.sh asan
stamp "ASan+UBSan"
scripts/sanitize.sh tsan
stamp "TSan"
