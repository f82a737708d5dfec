#!/usr/bin/env bash
# Set up, then evaluate the engine on every sample dataset in tests/data/datasets
# (copies of the shared samples, kept in the repository) or on the dataset
# folders given, printing one JSON summary line per dataset.
# MODE=track scripts/eval_samples.sh runs the tracking engine instead of detection alone.
set -euo pipefail
datasets=()
for d in "$@"; do datasets+=("$(realpath -- "$d")"); done  # relative to the caller's folder
cd "$(dirname "$0")/.."
scripts/setup.sh release
if ((${#datasets[@]} == 0)); then
  for d in tests/data/datasets/*/; do [ -f "$d/meta.json" ] && datasets+=("${d%/}"); done
  if ((${#datasets[@]} == 0)); then
    echo "eval_samples: no datasets in tests/data/datasets (broken checkout?)" >&2
    exit 2
  fi
fi
mkdir -p build/predictions
for d in "${datasets[@]}"; do
  build/bin/seamtrack eval "$d" --mode "${MODE:-detect}" --predictions "build/predictions/$(basename "$d").csv"
done
