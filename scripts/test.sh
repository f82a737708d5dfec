#!/usr/bin/env bash
# The README's test command (CI runs exactly this): install the Debian
# packages, build, and run every test --
#   1. release build: unit, integration and accuracy tests, then the 3-minute
#      soak alone (ctest);
#   2. the fuzz targets (clang + libFuzzer, FUZZ_RUNS inputs each);
#   3. clang-tidy over the project's own sources (scripts/tidy.sh; a finding fails);
#   4. unit + integration under ASan+UBSan, then under TSan; any report fails.
# Every stage runs even when an earlier one failed (one run shows everything);
# the exit code is non-zero when any failed. `scripts/test.sh --quick` runs
# stage 1 only.
set -uo pipefail
cd "$(dirname "$0")/.."
quick=0
[ "${1:-}" = "--quick" ] && quick=1

t0=$(date +%s)
failed=()
stage() {  # stage NAME COMMAND...
  local name=$1 s rc
  shift
  s=$(date +%s)
  echo "test.sh: === $name"
  "$@"
  rc=$?
  echo "test.sh: $name: $([ $rc -eq 0 ] && echo passed || echo "FAILED (exit $rc)") in $(( $(date +%s) - s )) s (at +$(( $(date +%s) - t0 )) s)"
  [ $rc -eq 0 ] || failed+=("$name")
  return $rc
}

stage "setup and release build" scripts/setup.sh release || { echo "test.sh: cannot build"; exit 1; }
stage "release tests (unit, integration, accuracy)" ctest --preset release -j"$(nproc)" --timeout 600 -LE soak
# The soak alone: its 100 ms heartbeat bound is about the service, not about
# whatever else the machine runs. -V: it prints its figures.
stage "soak" ctest --preset release --timeout 600 -L soak -V
if [ "$quick" = 0 ]; then
  stage "fuzzing" scripts/fuzz.sh
  stage "clang-tidy" scripts/tidy.sh
  stage "ASan+UBSan" scripts/sanitize.sh asan
  stage "TSan" scripts/sanitize.sh tsan
fi

if ((${#failed[@]})); then
  echo "test.sh: FAILED: ${failed[*]} (total $(( $(date +%s) - t0 )) s)"
  exit 1
fi
echo "test.sh: all stages passed in $(( $(date +%s) - t0 )) s"
