#!/usr/bin/env bash
# Set up .venv if needed, then encode and decode the bundled sample and print the result.
. "$(dirname "$0")/_venv.sh" test
cd "$root"
out="${TMPDIR:-/tmp}/tri-demo"
mkdir -p "$out"
sample="$("$PY" -c 'import codec, os; print(os.path.join(os.path.dirname(codec.__file__), "data", "astronaut-256.png"))')"
tri-encode "$sample" -o "$out/astronaut.tri" --density 0.02
tri-decode "$out/astronaut.tri" -o "$out/astronaut-decoded.png"
tri-info "$out/astronaut.tri" --compare "$sample"
echo "decoded picture: $out/astronaut-decoded.png"
