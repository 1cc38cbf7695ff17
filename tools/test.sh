#!/usr/bin/env bash
# Set up .venv if needed and run the test suite (extra pytest arguments pass through).
. "$(dirname "$0")/_venv.sh" test
cd "$root"
exec "$PY" -m pytest -q "$@"
