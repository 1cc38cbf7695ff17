"""Local relocation of refined mesh vertices.

After greedy refinement the point count is fixed; `relocate` then moves single vertices
to nearby grid pixels when that lowers the least-squares error (the exchange step of
Demaret, Dyn & Iske's adaptive thinning). The point count, the index order (the
progressive insertion order) and the four corners are kept.

A move ``v -> c`` is judged locally. Let ``N1`` be the 1-ring of ``v`` and ``R`` the
triangles touching ``v`` or ``N1``. The Delaunay triangulation changes only inside the
stars of ``v`` before and of ``c`` after the move; when both lie in ``R``, the new
triangles over ``R`` are those of the Delaunay triangulation of the corners and the
3-ring of ``v`` (``c`` in place of ``v``) that touch ``N1`` or ``c``, and they cover
exactly the area of ``R`` (a candidate failing that check is skipped). On both
triangulations of ``R`` the values of ``v`` and ``N1`` are refit by a small dense least
squares, the other vertices fixed, so the local error change is the global one.

A pass triangulates once; a move then replaces R's triangles in that mesh, so every
visit sees the current mesh and values. Wide images are cut into vertical strips whose
interiors are visited on threads, two strips apart at a time (`_sweep`); the points do
not depend on the number of threads. The threads share the points and the mesh
(`Shared`), each has its scratch (`Worker`). `codec.vertex_region` finds R and the new
triangles, `codec.fit.region_fit` solves the local least squares.

Measured at equal point counts (camera, astronaut and coffee at 0.4-2 % of the pixels):
+1.3..2.6 dB PSNR after the global refit. Relocating for the full mesh makes the earlier
progressive prefixes somewhat worse (-0.2..-1.3 dB at the level before last).
"""
import operator
from concurrent.futures import ThreadPoolExecutor
from collections import namedtuple

import numba
import numpy as np

from . import delaunay, fit
from ._jit import jit_noalloc, jit_step
from .coded_image import image3
from .vertex_region import (MAX_FREE, MAX_REGION, base_mesh, free_region, local_triangles,
                            new_local_meshes, new_region, new_sweep_mesh, release,
                            replace_region, rings)

MIN_GAIN = 1e-6   # a move must lower the squared error by more than this (float noise)
# Counts and flags passed to kernels are written np.int64(3), np.bool_(True): numba
# compiles a kernel again for every literal constant it is given (Literal[int](3) and
# Literal[int](4) are two signatures), which doubled the compile time of several here.
REVISIT_RINGS = 2  # a move changes the fits of the vertices up to 2 rings away

Points = namedtuple("Points", "px py values owner")
"""The relocation's state, shared by the threads of a sweep: the points ``px, py``, their
values ``values`` (n, channels: the last fit, refit around each move) and the owner of
each pixel ``owner`` (a vertex, or -1)."""

Candidates = namedtuple("Candidates", "grid offsets compass")
"""Where a vertex may move (`relocate`'s parameters): the pixels ``grid`` apart at the
grid steps ``offsets`` around it (`_offsets`), all or, with ``compass``, the nearest 8 and
the farther ones beside the best of those."""

Shared = namedtuple("Shared", "points image candidates sweep")
"""What all threads of a sweep work on: the `Points`, the image (h, w, channels), the
`Candidates` and the sweep's mesh and visit marks (`vertex_region.SweepMesh`)."""

Worker = namedtuple("Worker", "region meshes fit sums")
"""One thread's scratch: a `vertex_region.Region` and `vertex_region.LocalMeshes`, and a
`fit.RegionFit` with its `fit.TriangleSums`."""


def _new_worker(channels):
    """An empty `Worker` for an image of ``channels`` channels."""
    fit_work, sums = fit.region_scratch(MAX_FREE, MAX_REGION, channels)
    return Worker(region=new_region(channels), meshes=new_local_meshes(), fit=fit_work,
                  sums=sums)


@jit_step
def _best_move(shared, worker, v, nfree, e_old, visit, area):
    """The candidate pixel of ``v`` that lowers the region's error most (by more than
    `MIN_GAIN`): ``(x, y, triangle count)``, its triangles over R in ``region.best`` and
    the refit free values in ``region.best_values``; x = -1 if none does. With
    ``candidates.compass`` the candidates past the nearest 8 are tried only beside the
    best of those 8."""
    points, image, candidates, sweep = shared
    region, work = worker.region, worker.fit
    owner, px, py = points.owner, points.px, points.py
    width, height = owner.shape[1], owner.shape[0]
    channels = image.shape[2]
    best_e = e_old - MIN_GAIN
    best_x, best_y, best_n = -1, -1, 0
    ox, oy = px[v], py[v]
    grid, offsets = candidates.grid, candidates.offsets
    # candidates around the grid cell of v, so they are on the grid even if v is not
    gx, gy = ox - ox % grid, oy - oy % grid
    near_dx, near_dy = 0, 0  # the best of the nearest 8, in grid steps
    for oi in range(offsets.shape[0]):  # nearest first: the 8 before any farther one
        dx, dy = offsets[oi, 0], offsets[oi, 1]
        far = max(abs(dx), abs(dy)) > 1
        if candidates.compass and far and (best_x < 0 or max(abs(dx - near_dx),
                                                             abs(dy - near_dy)) > 1):
            continue
        cx = gx + dx * grid
        cy = gy + dy * grid
        if cx < 0 or cy < 0 or cx >= width or cy >= height or owner[cy, cx] >= 0:
            continue
        ncand = local_triangles(points, sweep, region, worker.meshes, v, cx, cy, visit, area)
        if ncand < 0:
            continue
        e_new = fit.region_fit(points, image, sweep.free_index, region.candidate, ncand, nfree,
                               np.bool_(False), v, visit, work, worker.sums)
        px[v], py[v] = ox, oy
        if e_new < best_e:
            best_e = e_new
            best_x, best_y, best_n = cx, cy, ncand
            if not far:
                near_dx, near_dy = dx, dy
            for i in range(nfree):
                for ch in range(channels):
                    region.best_values[i, ch] = work.solution[i, ch]
            for k in range(ncand):
                for i in range(3):
                    region.best[k, i] = region.candidate[k, i]
    return best_x, best_y, best_n


@jit_step
def _move(points, sweep, region, v, count, x, y, nreg, visit):
    """Move ``v`` to ``(x, y)`` with the mesh triangles ``region.best[:nreg]`` over R, and
    set the refit values of it and its 1-ring (of ``region.ring[:count]``); False
    (nothing changed) if the new triangles do not fit R's place."""
    if not replace_region(sweep, region, nreg, visit):
        return False
    points.owner[points.py[v], points.px[v]] = -1
    points.owner[y, x] = v
    points.px[v], points.py[v] = x, y
    for k in range(count):
        u = region.ring[k]
        s = sweep.free_index[u]
        if s >= 0:
            for ch in range(points.values.shape[1]):
                points.values[u, ch] = region.best_values[s, ch]
    return True


@jit_step
def _visit(shared, worker, v, strip):
    """Move vertex ``v`` to its best candidate, if any lowers the error; 1 if it moved.

    ``v + 1`` numbers the visit, which marks its rings and region (distinct from every
    other visit's)."""
    points, image, sweep, region = shared.points, shared.image, shared.sweep, worker.region
    visit = v + 1
    moved = 0
    count = rings(sweep, region, v, visit, np.int64(3), strip, np.bool_(False))
    if count < 0:
        return 0
    nfree, nreg, area = free_region(points, sweep, region, count, visit)
    if nfree >= 0:
        e_old = fit.region_fit(points, image, sweep.free_index, region.triangles, nreg, nfree,
                               np.bool_(True), v, visit, worker.fit, worker.sums)
        # singular: no baseline to compare moves against
        if np.isfinite(e_old) and base_mesh(points, region.ring, count, v, worker.meshes):
            x, y, ncand = _best_move(shared, worker, v, nfree, e_old, visit, area)
            if x >= 0 and ncand == nreg and _move(points, sweep, region, v, count, x, y, nreg,
                                                  visit):
                moved = 1
    release(region.ring, count, sweep.free_index)
    return moved


@jit_noalloc
def _visit_all(shared, worker, vertices, strip, in_strip, waits):
    """Visit ``vertices`` in order with a thread's ``worker``; the number of moves.

    With ``in_strip``, a vertex whose 4 rings leave its ``strip`` is not visited but set
    in ``waits``."""
    moved = 0
    for v in vertices:
        # a visit reads 3 rings, its move changes the 4th ring's rings; the check marks
        # with -(v + 1), which no visit uses
        if not in_strip or rings(shared.sweep, worker.region, v, -(v + 1), np.int64(4), strip,
                                 in_strip) >= 0:
            moved += _visit(shared, worker, v, strip)
        else:
            waits[v] = True
    return moved


def _triangulate(points, sweep, crew, order):
    """The sweep's mesh of the current points (inserted in ``order``, the corners' 4
    first), a triangle of each vertex and no visit marks; False if it failed."""
    mesh = sweep.mesh
    delaunay.init_rectangle(mesh, points.owner.shape[1], points.owner.shape[0])
    mesh.px[:] = points.px
    mesh.py[:] = points.py
    if delaunay.insert_all(mesh, order, delaunay.flip_stack(mesh)) != delaunay.OK:
        return False
    tri = mesh.tri[:3 * mesh.count[1]]
    sweep.vertex_triangle[:] = -1
    np.maximum.at(sweep.vertex_triangle, tri, np.arange(len(tri)) // 3)  # each one's last
    # visits are numbered by their vertex: the last sweep's marks must go
    sweep.vertex_visit[:] = 0
    sweep.triangle_visit[:] = 0
    for worker in crew:
        worker.sums.slot_visit[:] = 0
    return True


def _sweep(shared, crew, order, strip, pool, active):
    """Visit every ``active`` vertex but the corners once and make its best move; the
    number of moves, or -1 if the triangulation failed.

    ``shared``: what all threads work on; ``crew``: a `Worker` per thread. The mesh is
    triangulated once; a move replaces the triangles over R in it, so every visit sees
    the current mesh and values. With 3 strips or more (``strip`` of each vertex), the even strips are visited
    at the same time (threads of ``pool``, each with its worker of ``crew``), then the odd
    ones, each in index order; a vertex whose 4 rings leave its strip waits for the last,
    sequential, visits in index order. Visits in strips two apart touch disjoint data (a
    visit reads 3 rings around its vertex, its move changes only triangles of its
    3-ring), so the result is the same for any number of threads.
    """
    points = shared.points
    if not _triangulate(points, shared.sweep, crew, order):
        return -1
    strips = int(strip.max()) + 1
    waits = np.zeros(len(points.px), np.bool_)
    moved = 0
    active = active.copy()
    active[:4] = False
    if strips < 3:
        waits[:] = active
    else:
        members = [np.flatnonzero((strip == s) & active) for s in range(strips)]
        for phase in range(2):
            jobs = list(enumerate(members[phase::2]))
            moved += sum(pool.map(lambda job: _visit_all(shared, crew[job[0]], job[1], strip,
                                                         np.bool_(True), waits), jobs))
    return moved + _visit_all(shared, crew[0], np.flatnonzero(waits), strip, np.bool_(False),
                              waits)


def _near(mesh, changed, depth):
    """Vertices within ``depth`` edges of a ``changed`` one in ``mesh``."""
    tri = mesh.tri[:3 * mesh.count[1]].reshape(-1, 3)
    near = changed.copy()
    for _ in range(depth):
        near[tri[near[tri].any(axis=1)]] = True
    return near


def _strips(width, height, n):
    """How many vertical strips a sweep visits in parallel (fewer than 3: none).

    Strips at least 24 mean vertex spacings wide (so that most vertices' 4 rings stay
    inside theirs) and at most 8: the count depends on the image, not on the machine.
    """
    spacing = np.sqrt(width * height / n)
    count = int(width // max(24.0 * spacing, width / 8.0))
    return count if count >= 3 else 1


def _offsets(radius):
    """Grid steps ``(dx, dy)`` within ``radius`` but ``(0, 0)``, nearest first."""
    out = [(dx, dy) for dy in range(-radius, radius + 1) for dx in range(-radius, radius + 1)
           if (dx, dy) != (0, 0)]
    out.sort(key=lambda d: (d[0] * d[0] + d[1] * d[1]))
    return np.array(out, np.int64).reshape(-1, 2)


def _count(name, value, least):
    """``value`` as an int, checked to be an integer >= ``least``."""
    try:
        count = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer, not {value!r}") from None
    if count < least:
        raise ValueError(f"{name} must be at least {least}, not {count}")
    return count


def relocate(image, points, grid=1, passes=3, radius=1, compass=False):
    """Move vertices to nearby grid pixels where that lowers the least-squares error.

    The first pass visits every vertex but the corners once, in index order, and moves
    it to the candidate that lowers the squared error most (by more than `MIN_GAIN`), the
    values of it and its 1-ring refit; the values of all vertices are refit between
    passes. A later pass visits only the vertices within `REVISIT_RINGS` rings of one the
    last pass moved: the others would find what they found (the same files on camera,
    astronaut and coffee at 0.05-0.15 bpp, for 0-15% less time). The search stops early
    after a pass without a move.

    Parameters
    ----------
    image : array_like, shape (h, w) or (h, w, channels)
        The image in the coded value domain (as given to `fit.least_squares_fit`),
        values within +-2**31.
    points : array_like of int, shape (n, 2)
        Distinct ``(x, y)`` pixels in insertion order, the 4 image corners first in file
        order: (0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1). One-row and one-column
        images (whose points are lines) are returned unchanged.
    grid : int
        Moves go to pixels whose coordinates are multiples of ``grid``.
    passes : int
        Most visits of each vertex; 0 returns the points unchanged.
    radius : int
        Candidates are the ``(2 radius + 1)^2 - 1`` grid pixels around the vertex (up to
        ``radius`` grid steps in x and y), nearest first; occupied pixels are skipped.
    compass : bool
        Try the candidates past the nearest 8 only beside the best of those 8 (none if
        none of them lowers the error): about half the work of trying all of them.

    Returns
    -------
    ndarray of int64, shape (n, 2)
        The new points: same count and order, distinct, inside the image, the corners
        unchanged, moved points on multiples of ``grid``. The caller refits the values
        (`fit.least_squares_fit`, `fit.on_grid`).

    Raises
    ------
    ValueError
        For a malformed image or point set, or a bad ``grid``, ``passes`` or ``radius``.
    """
    # one compiled kernel for every sample type: float32 holds the coded integers of
    # 8 and 16-bit samples exactly, and floats well enough to choose moves
    img = np.ascontiguousarray(image3(image), np.float32)
    height, width = img.shape[:2]
    delaunay.check_size(width, height)
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.issubdtype(pts.dtype, np.integer):
        raise ValueError(f"points must be integers of shape (n, 2), not {pts.dtype} "
                         f"{pts.shape}")
    pts = pts.astype(np.int64)
    grid = _count("grid", grid, 1)
    passes = _count("passes", passes, 0)
    radius = _count("radius", radius, 0)
    if width < 2 or height < 2:  # a line: no triangles to improve
        return pts
    n = len(pts)
    corners = np.array([(0, 0), (width - 1, 0), (0, height - 1), (width - 1, height - 1)])
    if n < 4 or not (pts[:4] == corners).all():
        raise ValueError("the first 4 points must be the image corners (0, 0), (w-1, 0), "
                         "(0, h-1), (w-1, h-1)")
    px = pts[:, 0].copy()
    py = pts[:, 1].copy()
    if px.min() < 0 or py.min() < 0 or px.max() >= width or py.max() >= height:
        raise ValueError(f"points must lie inside the {width}x{height} image")
    owner = np.full((height, width), -1, np.int64)  # the owner of each pixel, if any
    owner[py, px] = np.arange(n)
    if (owner >= 0).sum() != n:
        raise ValueError("points must be distinct")
    if n == 4 or passes == 0 or radius == 0:
        return pts

    points = Points(px=px, py=py, values=img[py, px].astype(np.float64), owner=owner)
    return _passes(points, img, Candidates(grid, _offsets(radius), bool(compass)), passes)


def _passes(points, image, candidates, passes):
    """Up to ``passes`` sweeps of `relocate` over ``points`` (moved in place), the values
    refit globally before each; the new points."""
    px, py = points.px, points.py
    height, width = image.shape[:2]
    n = len(px)
    strips = _strips(width, height, n)
    workers = max(1, (strips + 1) // 2)
    shared = Shared(points, image, candidates, new_sweep_mesh(n))
    crew = [_new_worker(image.shape[2]) for _ in range(workers)]
    bits = max(1, int(max(width, height) - 1).bit_length())
    active = np.ones(n, np.bool_)
    with ThreadPoolExecutor(max(1, min(numba.get_num_threads(), workers))) as pool:
        for _ in range(passes):
            # the first fit starts from the image at the points, later ones from the last
            points.values[:] = fit.delaunay_fit(np.stack([px, py], 1), image, points.values)[1]
            # a Hilbert order makes the triangulation's point location walks short
            order = 4 + np.argsort(delaunay.hilbert_keys(px[4:], py[4:], bits), kind="stable")
            before = np.stack([px, py], 1)
            moved = _sweep(shared, crew, order, px * strips // width, pool, active)
            # < 0 cannot happen for distinct points inside: keep what we have; after a
            # pass without moves the next would see the same mesh and values
            if moved <= 0:
                break
            active = _near(shared.sweep.mesh, (before != np.stack([px, py], 1)).any(axis=1),
                           REVISIT_RINGS)
    return np.stack([px, py], 1)
