#!/usr/bin/env bash
# Set up if needed, then lint and run the whole test suite (slow, browser and database tests included).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
ruff check .
python -m pytest -q -ra "$@"
