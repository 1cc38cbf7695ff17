#!/usr/bin/env bash
# Regenerate every benchmark and assemble docs/benchmarks.md from their fragments.
# docs/benchmarks.md is written only here: edit the scripts, never the file.
# Usage: tools/bench.sh [--quick]   (--quick is passed to each benchmark script: a few
#        minutes in all; the full run takes about an hour on 2 shared cores)
#        tools/bench.sh --assemble    (only rebuild docs/benchmarks.md from the fragments)
. "$(dirname "$0")/_venv.sh" "test,bench"
cd "$root"
run=1
if [ "${1:-}" = "--assemble" ]; then
    run=0
    shift
fi
args=("$@")
mkdir -p docs

# Each script writes docs/bench_<name>.md; the report follows this order, and
# bench_progressive.py's closing table of targets (docs/bench_targets.md) ends it.
scripts=(refine rd progressive bounded speed format scale terrain)
if [ "$run" = 1 ]; then
    # bench_progressive's JPEG XL peer: cjxl/djxl from Debian's libjxl-tools
    if ! command -v djxl >/dev/null && command -v apt-get >/dev/null; then
        apt-get install -y -q libjxl-tools >/dev/null
    fi
    for name in "${scripts[@]}"; do
        echo "== tools/bench_$name.py ${args[*]}" >&2
        "$PY" "tools/bench_$name.py" "${args[@]}"
    done
fi

versions="$("$PY" -c 'import sys, numpy, numba, PIL
print(f"python {sys.version.split()[0]}, numpy {numpy.__version__}, "
      f"numba {numba.__version__}, Pillow {PIL.__version__}")')"
cpu="$(grep -m1 "model name" /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')"
{
    echo "# Benchmarks"
    echo
    echo "Assembled by \`tools/bench.sh${args[*]:+ ${args[*]}}\` on $(date -u '+%Y-%m-%d %H:%M UTC')"
    echo "from the fragments the benchmarks write (docs/bench_*.md); do not edit by hand. It"
    echo "reruns tools/bench_{$(IFS=,; echo "${scripts[*]}")}.py and includes the other fragments as they are."
    echo
    echo "- machine: $(nproc) cores, ${cpu:-unknown CPU}"
    echo "- $versions"
    for name in "${scripts[@]}"; do
        echo
        cat "docs/bench_$name.md"
    done
    # Fragments of the other tools (tools/bench_hostile.py --report, tools/bench_tiles.py,
    # web/bench.mjs...), as their last run wrote them; their titles are demoted a level.
    for fragment in docs/bench_*.md; do
        name="$(basename "$fragment" .md)"
        name="${name#bench_}"
        [[ " ${scripts[*]} targets " == *" $name "* ]] && continue
        echo
        sed '1s/^# /## /' "$fragment"
    done
    echo
    cat docs/bench_targets.md
} > docs/benchmarks.md
echo "wrote docs/benchmarks.md"
