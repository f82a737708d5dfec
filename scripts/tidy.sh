#!/usr/bin/env bash
# clang-tidy (.clang-tidy: every warning an error) over the project's own .cpp
# files -- clock/ vision/ sim/ dataset/ protocol/ service/ tools/ bench/, not
# tests/ -- and the project's headers they include, with the compile commands
# of build/ (scripts/setup.sh configures it). Exit 1 on any finding.
# Usage: scripts/tidy.sh [FILE...]   (default: every project .cpp in the build)
#   BUILD_DIR=build-debug scripts/tidy.sh   another build tree
#   JOBS=N                                  parallel clang-tidy runs (default nproc)
set -uo pipefail
cd "$(dirname "$0")/.."
root=$PWD
build=${BUILD_DIR:-build}
jobs=${JOBS:-$(nproc)}
dirs='clock|vision|sim|dataset|protocol|service|tools|bench'
command -v clang-tidy >/dev/null || { echo "tidy.sh: clang-tidy missing (Debian package clang-tidy)" >&2; exit 2; }
[ -f "$build/compile_commands.json" ] || { echo "tidy.sh: no $build/compile_commands.json (run scripts/setup.sh)" >&2; exit 2; }

if (($#)); then
  files=("$@")
else
  # Each translation unit once (seamtrackd_main.cpp is in two targets).
  mapfile -t files < <(python3 - "$build/compile_commands.json" "$root" "$dirs" <<'PY'
import json, re, sys
db, root, dirs = sys.argv[1], sys.argv[2], sys.argv[3]
pat = re.compile('^' + re.escape(root) + '/(' + dirs + ')/.*\\.cpp$')
print('\n'.join(sorted({e['file'] for e in json.load(open(db)) if pat.match(e['file'])})))
PY
)
fi
((${#files[@]})) || { echo "tidy.sh: no files to check" >&2; exit 2; }

s=$(date +%s)
log=$(mktemp)
trap 'rm -f "$log"' EXIT
# One clang-tidy per file, $jobs at a time; each prints its findings when done.
printf '%s\0' "${files[@]}" |
  xargs -0 -n 1 -P "$jobs" sh -c 'out=$(clang-tidy -p "$1" --quiet --header-filter="$2" "$3" 2>&1) || { printf "%s\n" "$out"; echo "tidy.sh: FINDING in $3"; exit 1; }' sh \
    "$build" "^$root/($dirs)/" | tee "$log"
rc=${PIPESTATUS[1]}
n=$(grep -c '^tidy.sh: FINDING' "$log")
if [ "$rc" -ne 0 ] || [ "$n" -ne 0 ]; then
  echo "tidy.sh: $n of ${#files[@]} files have findings ($(( $(date +%s) - s )) s)"
  exit 1
fi
echo "tidy.sh: ${#files[@]} files clean ($(( $(date +%s) - s )) s)"
