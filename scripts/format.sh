#!/usr/bin/env bash
# Format the C++ lines you changed, by .clang-format, and nothing else: the
# tree is hand-formatted close to .clang-format but not byte-identical to it,
# so a whole-file reformat would bury a change in noise (docs/contributing.md).
# Usage:
#   scripts/format.sh [BASE]          format the lines changed since BASE (committed,
#                                     staged or not) in the working tree
#   scripts/format.sh --check [BASE]  change nothing; print the diff and exit 1 when a
#                                     changed line is not formatted
#   scripts/format.sh --files FILE... format whole files (a new file, a file you own)
# BASE defaults to where the branch left main (git merge-base HEAD main).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v git-clang-format >/dev/null || { echo "format.sh: git-clang-format missing (Debian package clang-format)" >&2; exit 2; }

check=0
case "${1:-}" in
  --files) shift; exec clang-format -i --style=file "$@" ;;
  --check) check=1; shift ;;
esac
base=${1:-$(git merge-base HEAD main 2>/dev/null || echo HEAD)}

args=(--binary clang-format --style file --extensions cpp,hpp,h,cc)
if [ "$check" = 1 ]; then
  out=$(git clang-format "${args[@]}" --diff "$base" -- || true)
  case "$out" in
    ""|"no modified files to format"|"clang-format did not modify any files") echo "format.sh: changed lines since $base are formatted"; exit 0 ;;
  esac
  printf '%s\n' "$out"
  echo "format.sh: the lines above are not formatted (run scripts/format.sh $base)" >&2
  exit 1
fi
git clang-format "${args[@]}" --force "$base" -- || true
