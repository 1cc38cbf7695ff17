#!/usr/bin/env bash
# The web decoder's tests: node --test on web/test/ (unit, conformance, hostile input)
# and on web/browser/ (Chromium through playwright-core). Installs what is missing:
# node and npm, Debian's chromium (apt-get), web/node_modules (npm ci: playwright-core,
# typescript for the package's declarations, cesium for the terrain provider's tests). Needs the
# project's .venv (tools/test.sh makes it): the tests compare with the Python decoder.
set -euo pipefail
web="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
log="$web/.install.log"
updated=0
apt_install() {
    local sudo=""
    [ "$(id -u)" = 0 ] || sudo="sudo"
    echo "installing $* with apt-get (log: web/.install.log)" >&2
    if [ "$updated" = 0 ]; then $sudo apt-get update -qq >>"$log" 2>&1; updated=1; fi
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "$@" \
        >>"$log" 2>&1 || { cat "$log" >&2; exit 1; }
}
command -v node >/dev/null && command -v npm >/dev/null || apt_install nodejs npm
[ -x "${CHROMIUM:-/usr/bin/chromium}" ] || apt_install chromium
if [ ! -f "$web/node_modules/playwright-core/package.json" ] || [ ! -f "$web/node_modules/typescript/package.json" ] \
    || [ ! -f "$web/node_modules/cesium/package.json" ]; then
    echo "installing web/node_modules (npm ci)" >&2
    (cd "$web" && npm ci --no-audit --no-fund --loglevel=error)
fi
status=0
node --test "$web"/test/*.test.mjs || status=$?
node --test "$web"/browser/*.test.mjs || status=$?
exit "$status"
