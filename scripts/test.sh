#!/usr/bin/env bash
# Set up if needed, then lint, build the docs (a broken link or a page left out of the nav fails) and run the
# whole test suite (slow, browser and database tests included).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
ruff check .
mkdocs build --strict --quiet  # into build/site, git-ignored
python -m pytest -q -ra "$@"
