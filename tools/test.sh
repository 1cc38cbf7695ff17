#!/usr/bin/env bash
# Set up .venv if needed and run the test suite (extra pytest arguments pass through).
. "$(dirname "$0")/_venv.sh" test
cd "$root"
# With no arguments the web decoder's tests follow (web/run-tests.sh: node --test and
# Chromium, installed when missing); the suite fails if any part fails.
[ "$#" -gt 0 ] && exec "$PY" -m pytest -q "$@"
status=0
"$PY" -m pytest -q || status=$?
web/run-tests.sh || status=$?
exit "$status"
