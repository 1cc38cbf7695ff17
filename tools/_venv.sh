# Sourced by the tools: create .venv if missing and install the project into it.
# Usage: . tools/_venv.sh [extras]   (extras as in pyproject, e.g. "test" or "test,bench")
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
extras="${1:-test}"
if [ ! -x "$root/.venv/bin/python" ]; then
    python3 -m venv "$root/.venv"
fi
stamp="$root/.venv/.installed-$extras"
if [ ! -f "$stamp" ] || [ "$root/pyproject.toml" -nt "$stamp" ]; then
    log="$root/.venv/install.log"
    echo "installing the project into .venv (log: .venv/install.log)" >&2
    # build-backend chatter goes to the log; it is shown only if the install fails
    if ! { "$root/.venv/bin/python" -m pip install --quiet --upgrade pip &&
           "$root/.venv/bin/python" -m pip install --quiet -e "$root[$extras]"; } >"$log" 2>&1
    then
        cat "$log" >&2
        exit 1
    fi
    touch "$stamp"
fi
PY="$root/.venv/bin/python"
export PATH="$root/.venv/bin:$PATH"
