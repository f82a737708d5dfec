#!/usr/bin/env bash
# Build and run the unit and integration tests under a sanitizer preset, and
# fail on any report -- also one from a child process (seamtrackd, the camera
# simulator) whose exit code no test looks at: every report goes to a log file
# under build-<preset>/sanitizer-logs/, and any file there fails the run.
# Usage: scripts/sanitize.sh asan|tsan   (scripts/setup.sh must have run once)
set -euo pipefail
cd "$(dirname "$0")/.."
preset=${1:?usage: scripts/sanitize.sh asan|tsan}
case "$preset" in asan|tsan) ;; *) echo "sanitize: unknown preset $preset" >&2; exit 2;; esac

start=$(date +%s)
cmake --preset "$preset" >/dev/null
# Only what the unit and integration tests run: no benchmarks, no accuracy suite.
# The tsan build does not define unit_single_thread_tests (tests/CMakeLists.txt:
# the unit tests in which nothing starts a thread; TSan has nothing to find there).
targets=(unit_tests integration_tests protocol_unit_tests protocol_integration_tests seamtrackd seamtrack)
defined=$(ninja -C "build-$preset" -t targets all 2>/dev/null)
for optional in fuzz_replay_tests unit_single_thread_tests; do
  if grep -q "^$optional:" <<<"$defined"; then
    targets+=("$optional")
  fi
done
cmake --build --preset "$preset" -j"$(nproc)" --target "${targets[@]}"
built=$(date +%s)

logs="$PWD/build-$preset/sanitizer-logs"
rm -rf "$logs" && mkdir -p "$logs"
# The preset's options (halt_on_error, suppressions) plus a log file per process.
if [ "$preset" = asan ]; then
  export ASAN_OPTIONS="log_path=$logs/asan:detect_leaks=1:abort_on_error=0"
  export UBSAN_OPTIONS="log_path=$logs/ubsan:halt_on_error=1:print_stacktrace=1"
else
  export TSAN_OPTIONS="log_path=$logs/tsan:halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/tsan.supp"
fi
rc=0
ctest --test-dir "build-$preset" --output-on-failure -L '^(unit|integration)$' -j"$(nproc)" --timeout 900 || rc=$?
finished=$(date +%s)

reports=$(find "$logs" -type f | sort)
if [ -n "$reports" ]; then
  echo "sanitize($preset): $(echo "$reports" | wc -l) sanitizer report file(s):"
  for f in $reports; do echo "=== $f"; head -n 60 "$f"; done
  rc=1
fi
echo "sanitize($preset): build $((built - start)) s, tests $((finished - built)) s, reports: $( [ -n "$reports" ] && echo "$reports" | wc -l || echo 0), ctest exit $rc"
exit "$rc"
