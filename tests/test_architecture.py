"""The developer's guide's one-way rules, read from codec/'s imports (tools/floors.py):
no import cycle, the decoder side never imports the refinement or the encoder's rules,
the library never imports its CLI, only io.py and the Pillow plugin import Pillow, and
modules stay under 600 lines (web/tri.js aside: its length follows the spec's order),
functions under 100."""
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("floors", ROOT / "tools" / "floors.py")
floors = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(floors)

# What a decoder, an exporter or a tile-set reader runs...
DECODER_SIDE = ["decoder", "mesh", "raster", "delaunay", "format", "entropy", "quantize",
                "voids", "metadata", "export", "export.geometry", "export.formats",
                "export.terrain", "tiles.layout"]
# ...and what only the encoder needs: the refinement, relocation and their rooms, the
# encoder's rules (options, targets) and its tile tasks.
ENCODER_ONLY = ["encoder", "refine", "relocate", "vertex_region", "fit", "targets",
                "options", "tiles.encode", "tiles.batch", "tiles.cluster"]
PILLOW_HOMES = {"io", "pillow"}
# Importing these loads no numba, so that --help, --version, tri-info and checking the
# options answer without compiling (their numba-bound imports are deferred).
NUMBA_FREE = ["codec", "cli", "format", "metadata", "options", "targets"]
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 100


@pytest.fixture(scope="module")
def graph():
    modules = floors.read_graph()
    # the reader itself works: a graph it misread would pass every rule below
    assert len(modules) >= 20
    assert {"format", "entropy", "mesh"} <= set(floors.reaches(modules, "decoder"))
    assert modules["decoder"].imports["format"] is False  # a top-level import
    return modules


def test_no_import_cycle(graph):
    assert floors.cycles(graph) == []


def test_the_decoder_side_never_imports_the_encoder_rules(graph):
    broken = {}
    for name in DECODER_SIDE:
        if name in graph:
            found = (floors.reaches(graph, name) | {name}) & {
                m for m in graph if m in ENCODER_ONLY or m.startswith("relocate")}
            if found:
                broken[name] = sorted(found)
    assert broken == {}


def test_the_library_never_imports_its_cli(graph):
    importers = {name for name, m in graph.items() if "cli" in m.imports}
    assert importers <= {"__main__"}


def test_only_io_and_the_pillow_plugin_import_pillow(graph):
    assert {name for name, m in graph.items() if "PIL" in m.external} <= PILLOW_HOMES


def test_header_options_and_help_load_no_numba(graph):
    numba = {name for name, m in graph.items() if "numba" in m.external}
    assert "_jit" in numba
    loads = {name: sorted((floors.reaches(graph, name, deferred=False) | {name}) & numba)
             for name in NUMBA_FREE}
    assert loads == {name: [] for name in NUMBA_FREE}


def test_modules_stay_under_600_lines():
    paths = [p for p in (ROOT / "codec").rglob("*.py") if "__pycache__" not in p.parts]
    paths += [p for p in (ROOT / "web").glob("*.js") if p.name != "tri.js"]
    long = {str(p.relative_to(ROOT)): n for p in paths
            if (n := len(p.read_text().splitlines())) >= MAX_MODULE_LINES}
    assert long == {}


def test_functions_stay_under_100_lines(graph):
    assert floors.long_functions(graph, MAX_FUNCTION_LINES) == []


def test_the_rules_catch_a_cycle_a_long_function_and_a_late_pillow(tmp_path):
    """The checks above find what they look for (a package made to break them)."""
    package = tmp_path / "codec"
    (package / "tiles").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from . import b\n")
    (package / "b.py").write_text("def f():\n    from .tiles import c\n" + "    x = 1\n" * 99)
    (package / "tiles" / "__init__.py").write_text("")
    (package / "tiles" / "c.py").write_text("from .. import a\nimport PIL.Image\n")
    modules = floors.read_graph(package)
    assert floors.cycles(modules) == [["a", "b", "tiles.c", "a"]]
    assert modules["b"].imports == {"tiles": True, "tiles.c": True}  # deferred
    assert floors.long_functions(modules) == [("b", "f", 101)]
    assert modules["tiles.c"].external == {"PIL"}
    assert floors.reaches(modules, "tiles") == set()
