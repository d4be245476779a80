#!/usr/bin/env bash
# Set up if needed, then run the whole pipeline on the generated demo world (report in demo-out/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
cocotasks demo --out demo-out "$@"
