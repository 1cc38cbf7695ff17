#!/usr/bin/env python3
"""Coverage-guided fuzzing of the .tri decoder (atheris, libFuzzer for Python).

Every input must decode, whole (`codec.decode`) or fed in pieces (`codec.Decoder.feed`),
or raise `TriFormatError`; anything else, a hang past ``-timeout`` seconds or memory past
``-rss_limit_mb`` is a finding, written by libFuzzer as ``crash-*``/``timeout-*`` in the
current folder. The corpus is seeded with the conformance files (valid and invalid).
The first input byte picks the mode: bit 0 clear, the whole file; set, pieces of
``1 + byte // 4`` bytes; bit 1 set, both CRCs are repaired first (`fuzz.repair_crcs`),
so that mutations reach the header and stream parsers.

The tests run a short bounded pass (``tests/test_fuzz.py``); a long one::

    python tools/fuzz_atheris.py -max_total_time=3600 -timeout=5 -rss_limit_mb=4096

Other libFuzzer flags pass through (``-runs=N``, ``-jobs=N``, a corpus folder).
"""
import shutil
import sys
import tempfile
import types
import warnings
from pathlib import Path

import atheris

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import codec  # noqa: E402
from fuzz import repair_crcs  # noqa: E402
from codec import decoder, entropy, format as fmt, mesh, quantize  # noqa: E402

# Coverage of the Python code only: numba compiles its kernels from their bytecode, which
# instrumentation would break (atheris.instrument_imports makes them fail to type).
_PYTHON_ONLY = (fmt, decoder, quantize, entropy, mesh)

MAX_PIXELS = 1 << 20  # the limit branch is covered; big legal images would only be slow
SEEDS = sorted((ROOT / "tests" / "data" / "conformance").rglob("*.tri"))


def instrument():
    """Instrument the plain Python functions and methods of `_PYTHON_ONLY`."""
    seen = set()
    for module in _PYTHON_ONLY:
        for value in list(vars(module).values()):
            members = vars(value).values() if isinstance(value, type) else [value]
            for fn in members:
                fn = getattr(fn, "fget", fn)  # properties
                if isinstance(fn, types.FunctionType) and fn.__module__ == module.__name__ \
                        and id(fn) not in seen:
                    seen.add(id(fn))
                    atheris.instrument_func(fn)


def one_input(data):
    """Decode ``data[1:]`` in the mode ``data[0]`` picks; only TriFormatError may escape."""
    if not data:
        return
    mode, body = data[0], data[1:]
    if mode & 2:
        body = repair_crcs(body)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", codec.TruncatedFileWarning)
        try:
            if not mode & 1:
                codec.decode(body, max_pixels=MAX_PIXELS)
            else:
                piece = 1 + mode // 4
                dec = codec.Decoder(max_pixels=MAX_PIXELS)
                for start in range(0, len(body), piece):
                    dec.feed(body[start:start + piece])
                if dec.header is not None and dec.levels_done:
                    dec.image()
        except codec.TriFormatError:
            pass


def seed_corpus(folder):
    """Copy the conformance files into ``folder``, each as both modes' input."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for path in SEEDS:
        data = path.read_bytes()
        (folder / f"{path.stem}-whole").write_bytes(b"\x02" + data)
        (folder / f"{path.stem}-pieces").write_bytes(b"\x1f" + data)
    return folder


def main():
    args = sys.argv[1:]
    corpora = [a for a in args if not a.startswith("-")]
    scratch = None
    if not corpora:  # a fresh corpus seeded by the conformance files
        scratch = tempfile.mkdtemp(prefix="tri-fuzz-")
        args.append(str(seed_corpus(scratch)))
    else:
        for folder in corpora:
            seed_corpus(folder)
    instrument()
    try:
        atheris.Setup([sys.argv[0], *args], one_input)
        atheris.Fuzz()
    finally:
        if scratch:
            shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
