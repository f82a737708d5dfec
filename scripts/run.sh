#!/usr/bin/env bash
# Set up and run the main job: seamtrackd on its simulated GigE camera (default
# configuration: Modbus TCP on 127.0.0.1:1502, HTTP on 127.0.0.1:8080). It
# prints the live page, metrics, snapshot and status URLs and the Modbus port,
# and runs until SIGINT/SIGTERM (Ctrl-C). Extra arguments go to seamtrackd,
# e.g. scripts/run.sh --camera 192.168.1.20 --config deploy/seamtrack.yaml
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh release
exec build/bin/seamtrackd "$@"
