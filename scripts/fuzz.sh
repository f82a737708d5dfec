#!/usr/bin/env bash
# Build the libFuzzer targets with clang (build-fuzz/, only the fuzz targets and
# the readers they drive) and run each one; non-zero exit on any finding (crash,
# sanitizer report, leak, timeout, out-of-memory). docs/fuzzing.md.
#
#   scripts/fuzz.sh                    every target of tests/fuzz/fuzz_targets.def
#   scripts/fuzz.sh fuzz_truth_csv ... only these
# Environment:
#   FUZZ_RUNS=100000       inputs per target (libFuzzer -runs)
#   FUZZ_MAX_TIME=600      safety cap in seconds per target (-max_total_time)
#   FUZZ_TIMEOUT=10        one input running longer is a finding (-timeout, seconds)
#   FUZZ_RSS_MB=2048       memory cap (-rss_limit_mb)
#   FUZZ_JOBS=2            build parallelism
#   FUZZ_PARALLEL=nproc    targets fuzzed at once (one core each)
#   FUZZ_BUILD_DIR=build-fuzz
#   FUZZ_OPTIONAL=1        no clang / libFuzzer runtime: print "skipped" and exit 0
#   FUZZ_KEEP_CORPUS=DIR   keep the grown working corpora in DIR/<target>/ (default: temp, deleted)
# The committed corpus tests/fuzz/corpus/<target>/ is only read (second corpus
# directory); new inputs go to a temporary working corpus.
set -euo pipefail
cd "$(dirname "$0")/.."
src=$(pwd)

runs=${FUZZ_RUNS:-100000}
max_time=${FUZZ_MAX_TIME:-600}
timeout=${FUZZ_TIMEOUT:-10}
rss_mb=${FUZZ_RSS_MB:-2048}
jobs=${FUZZ_JOBS:-2}
build=${FUZZ_BUILD_DIR:-build-fuzz}
cxx=${FUZZ_CXX:-clang++}
cc=${FUZZ_CC:-clang}

skip_or_fail() {
  echo "fuzz: $1" >&2
  if [ "${FUZZ_OPTIONAL:-0}" = 1 ]; then
    echo "fuzz: skipped: no clang (FUZZ_OPTIONAL=1)"
    exit 0
  fi
  echo "fuzz: install the Debian packages clang and libclang-rt-14-dev (or set FUZZ_OPTIONAL=1 to skip)" >&2
  exit 1
}

# --- toolchain check: clang and libFuzzer's runtime (libclang-rt-14-dev) -------
command -v "$cxx" >/dev/null 2>&1 || skip_or_fail "no $cxx on PATH"
command -v "$cc" >/dev/null 2>&1 || skip_or_fail "no $cc on PATH"
probe=$(mktemp -d)
trap 'rm -rf "$probe"' EXIT
printf '#include <cstddef>\n#include <cstdint>\nextern "C" int LLVMFuzzerTestOneInput(const std::uint8_t*, std::size_t) { return 0; }\n' \
  >"$probe/p.cpp"
if ! "$cxx" -fsanitize=fuzzer,address,undefined "$probe/p.cpp" -o "$probe/p" >"$probe/log" 2>&1; then
  cat "$probe/log" >&2
  skip_or_fail "$cxx cannot link -fsanitize=fuzzer,address,undefined (libFuzzer runtime missing: libclang-rt-14-dev)"
fi

# --- targets ---------------------------------------------------------------------
declare -A max_len
all=()
while IFS= read -r line; do
  if [[ $line =~ ^SEAMTRACK_FUZZ_TARGET\(([a-z0-9_]+),\ *([0-9]+)\) ]]; then
    all+=("${BASH_REMATCH[1]}")
    max_len[${BASH_REMATCH[1]}]=${BASH_REMATCH[2]}
  fi
done <tests/fuzz/fuzz_targets.def
targets=("$@")
((${#targets[@]})) || targets=("${all[@]}")
for t in "${targets[@]}"; do
  [ -n "${max_len[$t]:-}" ] || { echo "fuzz: unknown target $t (known: ${all[*]})" >&2; exit 2; }
done

# --- build -------------------------------------------------------------------------
t0=$(date +%s)
echo "fuzz: configuring $build (clang, SEAMTRACK_FUZZ=ON)"
CC=$cc CXX=$cxx cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSEAMTRACK_FUZZ=ON \
  -DCMAKE_CXX_COMPILER="$cxx" >"$probe/configure.log" 2>&1 || {
  cat "$probe/configure.log" >&2
  echo "fuzz: configure failed" >&2
  exit 1
}
echo "fuzz: building ${targets[*]} (-j$jobs)"
cmake --build "$build" -j"$jobs" --target "${targets[@]}"
t1=$(date +%s)
echo "fuzz: build took $((t1 - t0)) s"

# --- run ---------------------------------------------------------------------------
artifacts="$src/$build/fuzz-artifacts"
mkdir -p "$artifacts"
work_root=${FUZZ_KEEP_CORPUS:-$probe/work}
# A smaller quarantine and malloc stack keep the page-fault churn (and the run
# time) down by half; use-after-free is still caught for recently freed memory.
export ASAN_OPTIONS="detect_leaks=1:quarantine_size_mb=16:malloc_context_size=10:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:${UBSAN_OPTIONS:-}"
if command -v llvm-symbolizer >/dev/null 2>&1; then export ASAN_SYMBOLIZER_PATH=$(command -v llvm-symbolizer); fi

# One target: runs libFuzzer, writes its summary line to $art/summary and
# returns non-zero on a finding. Up to $par targets run at once (one core each).
run_target() {
  local t=$1 rc_target=0 line_out bin corpus work art dict log args start_ns rc wall done_line n s execs crash report note
  bin="$src/$build/bin/$t"
  corpus="$src/tests/fuzz/corpus/$t"
  work="$work_root/$t"
  art="$artifacts/$t"
  rm -rf "$art"
  mkdir -p "$work" "$art"
  dict=()
  [ -f "$src/tests/fuzz/dict/$t.dict" ] && dict=(-dict="$src/tests/fuzz/dict/$t.dict")
  log="$art/fuzz.log"
  args=(-runs="$runs" -max_total_time="$max_time" -max_len="${max_len[$t]}" -timeout="$timeout"
    -rss_limit_mb="$rss_mb" -malloc_limit_mb="$rss_mb" -print_final_stats=1 "${dict[@]}"
    -artifact_prefix="$art/")
  echo "fuzz: $t: $bin ${args[*]} <work> $corpus"
  start_ns=$(date +%s%N)
  set +e
  "$bin" "${args[@]}" "$work" "$corpus" >"$log" 2>&1
  rc=$?
  set -e
  wall=$(awk -v a="$start_ns" -v b="$(date +%s%N)" 'BEGIN { printf "%.1f", (b - a) / 1e9 }')
  done_line=$(grep -E '^Done [0-9]+ runs in [0-9]+ second' "$log" | tail -1 || true)
  n=$(sed -E 's/^Done ([0-9]+) runs in ([0-9]+) second.*/\1/' <<<"$done_line")
  s=$(sed -E 's/^Done ([0-9]+) runs in ([0-9]+) second.*/\2/' <<<"$done_line")
  execs=$(awk -v n="${n:-0}" -v w="$wall" 'BEGIN { printf "%.0f", (w > 0 ? n / w : 0) }')
  crash=$(find "$art" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' -o -name 'oom-*' \) |
    head -1)
  report=$(grep -E -m1 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:|FUZZ FINDING|terminate called' \
    "$log" || true)
  if [ "$rc" -ne 0 ] || [ -n "$crash" ] || [ -n "$report" ] || [ -z "$done_line" ]; then
    rc_target=1
    line_out="$(printf '%-22s FINDING (exit %s) %s' "$t" "$rc" "${report:-see log}")"
    echo "fuzz: $t: FINDING (libFuzzer exit $rc)" >&2
    grep -E -A30 'FUZZ FINDING|ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:|terminate called' \
      "$log" | head -60 >&2 || tail -40 "$log" >&2
    echo "fuzz: full log: $log" >&2
    if [ -n "$crash" ]; then
      echo "fuzz: reproduce:   $bin $crash" >&2
      echo "fuzz:   (gcc only: SEAMTRACK_FUZZ_TARGET=$t SEAMTRACK_FUZZ_FILE=$crash build/bin/fuzz_replay_tests --gtest_filter='FuzzReplayFile.*')" >&2
      echo "fuzz: minimize:    $bin -minimize_crash=1 -runs=10000 -artifact_prefix=$art/min- $crash" >&2
      echo "fuzz: after the fix, keep it as a regression seed: cp $crash tests/fuzz/corpus/$t/regress-<what>" >&2
    fi
  else
    note=""
    ((n < runs)) && note=" (stopped by the ${max_time} s cap before $runs runs)"
    line_out="$(printf '%-22s %9s runs in %4s s (wall %6s s) %7s exec/s  no finding%s' "$t" "$n" "$s" "$wall" \
      "$execs" "$note")"
    echo "fuzz: $t: $n runs in $s s (wall $wall s), $execs exec/s, no finding$note"
  fi
  echo "${line_out}" >"$art/summary"
  return "$rc_target"
}

# FUZZ_PARALLEL targets at a time (default: the number of cores), each on one core.
par=${FUZZ_PARALLEL:-$(nproc)}
status=0
pids=()
for t in "${targets[@]}"; do
  while (($(jobs -rp | wc -l) >= par)); do wait -n || true; done
  run_target "$t" &
  pids+=($!)
done
for pid in "${pids[@]}"; do wait "$pid" || status=1; done
summary=()
for t in "${targets[@]}"; do
  summary+=("$(cat "$artifacts/$t/summary" 2>/dev/null || printf '%-22s FINDING (no result)' "$t")")
done

t2=$(date +%s)
echo
echo "fuzz: summary (build $((t1 - t0)) s, fuzzing $((t2 - t1)) s, total $((t2 - t0)) s)"
for line in "${summary[@]}"; do echo "  $line"; done
if [ "$status" -ne 0 ]; then
  echo "fuzz: FAILED: findings above (artifacts and logs in $artifacts/)" >&2
else
  echo "fuzz: ok"
fi
exit "$status"
