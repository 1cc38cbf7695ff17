#!/usr/bin/env python3
"""The floors of codec/: who imports whom, read from the source (nothing is imported).

A module's floor is the longest chain of imports from it down to a module that imports no
other module of codec/ (floor 0). An arrow is one module importing another, at the top of
the file or inside a function (a deferred import, drawn dashed: it still runs when called).
Importing ``tiles.layout`` from outside ``tiles`` also runs ``tiles/__init__.py``, so such
an import is an arrow to the package as well.

    python tools/floors.py                 # floors, arrows and counts on stdout
    python tools/floors.py --svg docs/floors.svg --doc docs/architecture.md
    python tools/floors.py --text          # the text picture alone

tests/test_architecture.py reads the same graph to hold the developer's guide's rules.
"""
import argparse
import ast
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent / "codec"
PACKAGE = "codec"


@dataclass
class Module:
    name: str  # "decoder", "tiles.layout", "tiles" for tiles/__init__.py, "codec" for the root
    path: Path
    imports: dict = field(default_factory=dict)  # module name -> True when every import is deferred
    external: set = field(default_factory=set)  # top-level names of other packages imported


def module_name(path, root=ROOT):
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts) or PACKAGE


def _package_of(name, path):
    """The package a module's relative imports start from, as a list of parts."""
    parts = [] if name == PACKAGE else name.split(".")
    return parts if path.name == "__init__.py" else parts[:-1]


def _targets(node, package, names):
    """The codec modules an import statement names (as names known in ``names``), or an
    external package name as ("", top)."""
    if isinstance(node, ast.Import):
        for alias in node.names:
            top, _, rest = alias.name.partition(".")
            if top == PACKAGE:
                yield rest or PACKAGE
            else:
                yield "", top
        return
    if node.level == 0:
        top, _, rest = (node.module or "").partition(".")
        if top != PACKAGE:
            yield "", top
            return
        base = rest.split(".") if rest else []
    else:
        base = package[:len(package) - (node.level - 1)] if node.level > 1 else list(package)
        base = base + (node.module.split(".") if node.module else [])
    stem = ".".join(base) or PACKAGE
    submodules = [".".join(base + [a.name]) for a in node.names]
    found = [s for s in submodules if s in names]
    if found:  # from . import entropy, voids: the submodules themselves
        yield from found
        if node.module:
            yield stem
    else:
        yield stem


def _deferred_nodes(tree):
    """The import statements inside functions (run when the function runs)."""
    deferred = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            deferred.update(id(n) for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom)))
    return deferred


def _type_checking_nodes(tree):
    """Imports under ``if TYPE_CHECKING:`` (never run)."""
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            skipped.update(id(n) for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom)))
    return skipped


def read_graph(root=ROOT):
    """Every module of the package at ``root`` with the modules it imports."""
    paths = sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)
    modules = {module_name(p, root): Module(module_name(p, root), p) for p in paths}
    for module in modules.values():
        tree = ast.parse(module.path.read_text(), str(module.path))
        deferred, skipped = _deferred_nodes(tree), _type_checking_nodes(tree)
        package = _package_of(module.name, module.path)
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)) or id(node) in skipped:
                continue
            for target in _targets(node, package, modules):
                if isinstance(target, tuple):
                    if target[1] != "__future__":
                        module.external.add(target[1])
                    continue
                for name in _with_packages(target, module.name):
                    if name in modules and name != module.name:
                        lazy = id(node) in deferred
                        module.imports[name] = module.imports.get(name, True) and lazy
    return modules


def _with_packages(target, importer):
    """``target`` and the packages Python runs first to import it, save the importer's own."""
    parts = target.split(".")
    for i in range(1, len(parts)):
        package = ".".join(parts[:i])
        if not (importer == package or importer.startswith(package + ".")):
            yield package
    yield target


def arrows(modules):
    """(importer, imported, deferred) for every arrow, sorted."""
    return sorted((m.name, t, lazy) for m in modules.values() for t, lazy in m.imports.items())


def cycles(modules):
    """Each import cycle found, as the list of modules around it (empty: none)."""
    found, state = [], {}  # state: 1 on the current path, 2 done

    def visit(name, path):
        state[name] = 1
        for target in sorted(modules[name].imports):
            if state.get(target) == 1:
                found.append(path[path.index(target):] + [target])
            elif target not in state:
                visit(target, path + [target])
        state[name] = 2

    for name in sorted(modules):
        if name not in state:
            visit(name, [name])
    return found


def floors(modules):
    """Module name -> its floor (the longest chain of imports down to a leaf)."""
    floor = {}

    def height(name, seen=()):
        if name not in floor:
            below = [height(t, seen + (name,)) for t in modules[name].imports if t not in seen]
            floor[name] = 1 + max(below) if below else 0
        return floor[name]

    for name in modules:
        height(name)
    return floor


def reaches(modules, start, deferred=True):
    """Every module ``start`` imports, directly or through others (with ``deferred``
    False, only through imports at the top of a file: what importing ``start`` runs)."""
    seen, todo = set(), [start]
    while todo:
        for target, lazy in modules[todo.pop()].imports.items():
            if target not in seen and (deferred or not lazy):
                seen.add(target)
                todo.append(target)
    return seen


def long_functions(modules, limit=100):
    """(module, function, lines) for each function or method of ``limit`` lines or more."""
    found = []
    for module in modules.values():
        tree = ast.parse(module.path.read_text(), str(module.path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines >= limit:
                    found.append((module.name, node.name, lines))
    return sorted(found)


def by_floor(modules):
    floor = floors(modules)
    rows = {}
    for name in sorted(modules):
        rows.setdefault(floor[name], []).append(name)
    return [rows[f] for f in sorted(rows, reverse=True)]


def text_picture(modules):
    """The floors top to bottom, each module with what it imports (deferred in brackets)."""
    floor = floors(modules)
    lines = []
    for row in by_floor(modules):
        lines.append(f"floor {floor[row[0]]}")
        for name in row:
            imports = sorted(modules[name].imports, key=lambda t: (-floor[t], t))
            shown = [f"({t})" if modules[name].imports[t] else t for t in imports]
            lines.append(f"  {name:<16} -> {' '.join(shown)}" if shown else f"  {name}")
    return "\n".join(lines)


BOX_W, BOX_H, GAP_X, GAP_Y, MARGIN, LABEL_W = 128, 26, 14, 64, 20, 60
SIDES = {"decoder side": "#e3edfb", "encoder only": "#fbe9d7", "outer": "#eef0ee"}


def sides(modules):
    """Module -> "decoder side" (what `decoder` runs), "encoder only" (what `encoder` runs
    besides), or "outer" (the CLI, plugins, tiles, exporters)."""
    decoder = reaches(modules, "decoder") | {"decoder"} if "decoder" in modules \
        else set()
    encoder = reaches(modules, "encoder") | {"encoder"} if "encoder" in modules else set()
    return {name: "decoder side" if name in decoder else "encoder only" if name in encoder
            else "outer" for name in modules}


def _ordered_rows(modules, rows, sweeps=4):
    """The rows with fewer crossings: each module placed at the mean position of those
    it imports (rows below) or of its importers (rows above), a few sweeps each way."""
    importers = {name: [m for m in modules if name in modules[m].imports] for name in modules}
    rows = [list(r) for r in rows]

    def place(row, neighbours, at):
        def key(name):
            found = [at[n] for n in neighbours(name) if n in at]
            return (sum(found) / len(found) if found else at.get(name, 0.0), name)
        row.sort(key=key)

    for _ in range(sweeps):
        for above, below in ((False, True), (True, False)):
            order = range(len(rows) - 2, -1, -1) if below else range(1, len(rows))
            for i in order:
                at = {n: j - (len(r) - 1) / 2 for r in rows for j, n in enumerate(r)}
                place(rows[i], (lambda n: modules[n].imports) if below else
                      (lambda n: importers[n]), at)
    return rows


def svg_picture(modules):
    """Plain SVG: one row of boxes per floor, the top floor at the top, an arrow per import
    (dashed when deferred) from the bottom of the importer to the top of the imported;
    boxes coloured by `sides`."""
    rows = _ordered_rows(modules, by_floor(modules))
    floor, side = floors(modules), sides(modules)
    widest = max(len(r) for r in rows)
    width = MARGIN * 2 + LABEL_W + widest * (BOX_W + GAP_X)
    height = MARGIN * 2 + len(rows) * (BOX_H + GAP_Y) + 40
    where = {}
    for i, row in enumerate(rows):
        indent = (widest - len(row)) * (BOX_W + GAP_X) // 2
        for j, name in enumerate(row):
            where[name] = (MARGIN + LABEL_W + indent + j * (BOX_W + GAP_X),
                           MARGIN + i * (BOX_H + GAP_Y))
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'font-family="monospace" font-size="12">',
           '<defs><marker id="head" viewBox="0 0 8 8" refX="8" refY="4" markerWidth="6" '
           'markerHeight="6" orient="auto"><path d="M0,0 L8,4 L0,8 z" fill="#667"/></marker></defs>',
           f'<rect width="{width}" height="{height}" fill="white"/>']
    for row in rows:
        out.append(f'<text x="{MARGIN}" y="{where[row[0]][1] + 17}" fill="#889">'
                   f'floor {floor[row[0]]}</text>')
    for importer, imported, lazy in arrows(modules):
        (x1, y1), (x2, y2) = where[importer], where[imported]
        dash = ' stroke-dasharray="4,3"' if lazy else ""
        out.append(f'<line x1="{x1 + BOX_W // 2}" y1="{y1 + BOX_H}" x2="{x2 + BOX_W // 2}" '
                   f'y2="{y2}" stroke="#99a" stroke-width="0.8"{dash} marker-end="url(#head)"/>')
    for name, (x, y) in where.items():
        out.append(f'<rect x="{x}" y="{y}" width="{BOX_W}" height="{BOX_H}" rx="4" '
                   f'fill="{SIDES[side[name]]}" stroke="#446"/>')
        out.append(f'<text x="{x + BOX_W // 2}" y="{y + 17}" text-anchor="middle">{name}</text>')
    x = MARGIN + LABEL_W
    for label, colour in SIDES.items():
        out.append(f'<rect x="{x}" y="{height - MARGIN - 32}" width="14" height="14" '
                   f'fill="{colour}" stroke="#446"/>')
        out.append(f'<text x="{x + 20}" y="{height - MARGIN - 20}">{label}</text>')
        x += 150
    out.append(f'<text x="{MARGIN + LABEL_W}" y="{height - MARGIN}" fill="#667">'
               f'{summary(modules)}; dashed: deferred imports</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def summary(modules):
    floor = floors(modules)
    every = arrows(modules)
    deferred = sum(lazy for *_, lazy in every)
    return (f"{len(modules)} modules on {max(floor.values()) + 1} floors (0..{max(floor.values())}), "
            f"{len(every)} arrows ({deferred} deferred), {len(cycles(modules))} cycles")


DOC_BEGIN, DOC_END = "<!-- floors: begin (tools/floors.py --doc) -->", "<!-- floors: end -->"


def write_doc(path, modules):
    """Replace the text picture between the markers of ``path`` with today's."""
    text = path.read_text()
    if DOC_BEGIN not in text or DOC_END not in text:
        raise SystemExit(f"{path}: no {DOC_BEGIN!r} ... {DOC_END!r} block to replace")
    head, rest = text.split(DOC_BEGIN, 1)
    tail = rest.split(DOC_END, 1)[1]
    block = f"{DOC_BEGIN}\n```\n{summary(modules)}\n\n{text_picture(modules)}\n```\n{DOC_END}"
    path.write_text(head + block + tail)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--svg", type=Path, help="write the picture as SVG here")
    parser.add_argument("--doc", type=Path, help="rewrite the text picture in this Markdown file")
    parser.add_argument("--text", action="store_true", help="print the text picture only")
    args = parser.parse_args(argv)
    modules = read_graph()
    if args.svg:
        args.svg.write_text(svg_picture(modules))
    if args.doc:
        write_doc(args.doc, modules)
    if args.svg or args.doc:
        return
    if args.text:
        print(text_picture(modules))
        return
    print(summary(modules))
    print(text_picture(modules))
    for path in cycles(modules):
        print("cycle:", " -> ".join(path))


if __name__ == "__main__":
    sys.exit(main())
