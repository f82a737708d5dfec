#!/usr/bin/env bash
# Set up, then evaluate the engine on every dataset in ../shared/datasets (or
# the folders given), printing one JSON summary line per dataset.
# MODE=track scripts/eval_samples.sh runs the tracking engine instead of detection alone.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh release
datasets=("$@")
if ((${#datasets[@]} == 0)); then
  for d in ../shared/datasets/*/; do [ -f "$d/meta.json" ] && datasets+=("${d%/}"); done
fi
if ((${#datasets[@]} == 0)); then
  echo "run: no datasets found (pass dataset folders as arguments)" >&2
  exit 2
fi
mkdir -p build/predictions
for d in "${datasets[@]}"; do
  build/bin/seamtrack eval "$d" --mode "${MODE:-detect}" --predictions "build/predictions/$(basename "$d").csv"
done
