#!/usr/bin/env bash
# Set up if needed, then lint and run the whole test suite (slow, browser and database tests included; its
# tests/docs builds the docs strictly, so a broken link or a page left out of the nav fails).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
ruff check .
python -m pytest -q -ra "$@"
