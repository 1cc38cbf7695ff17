"""Greedy refinement (Algorithm 1 of da Silva et al. 2018), incremental as in hmm.

Start from the image corners; repeatedly insert the candidate pixel of the triangle with
the highest metric value, where a triangle's candidate is its non-vertex pixel of largest
``|e|`` (``|e| / k`` for LMAE/LAVS). After an insertion only the triangles that changed
are rescanned; each keeps its candidate, score, max error and squared-error sum, and a
heap with back-indices gives the worst one. Metric ties go to the larger max error, so a
triangle that still has error is refined even when its metric is 0 (sigma = 0).

Errors are measured against what the decoder draws: vertex values are the image rounded
half up to integers, planes are rounded as in `codec.raster`. The image is taken in the
coded value domain (integers for 8/16-bit data, ``(v - offset) / step`` for float grids).
"""
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from . import delaunay, metrics, raster
from . import targets
from ._jit import jit_inline, jit_noalloc
from .format import metric_id
from .coded_image import image3

State = namedtuple("State", "image curv values cand score maxabs sse heap heap_pos eheap "
                            "eheap_pos dirty is_dirty stack totals sizes z skip q r dq dr stats "
                            "coefs grid")

DONE = 0
PAUSED = 1


# ---- a max-heap of triangles ordered by (key1, key2), with back-indices -------------

@jit_inline
def _above(k1, k2, a, b):
    return k1[a] > k1[b] or (k1[a] == k1[b] and k2[a] > k2[b])


@jit_inline
def _sift_up(heap, pos, k1, k2, i):
    t = heap[i]
    while i > 0:
        parent = (i - 1) >> 1
        s = heap[parent]
        if not _above(k1, k2, t, s):
            break
        heap[i] = s
        pos[s] = i
        i = parent
    heap[i] = t
    pos[t] = i


@jit_inline
def _sift_down(heap, pos, k1, k2, i, n):
    t = heap[i]
    while True:
        child = 2 * i + 1
        if child >= n:
            break
        if child + 1 < n and _above(k1, k2, heap[child + 1], heap[child]):
            child += 1
        s = heap[child]
        if not _above(k1, k2, s, t):
            break
        heap[i] = s
        pos[s] = i
        i = child
    heap[i] = t
    pos[t] = i


@jit_inline
def heap_push(heap, pos, k1, k2, n, t):
    heap[n] = t
    _sift_up(heap, pos, k1, k2, n)
    return n + 1


@jit_inline
def heap_remove(heap, pos, k1, k2, n, t):
    i = pos[t]
    if i < 0:
        return n
    pos[t] = -1
    n -= 1
    if i < n:
        moved = heap[n]
        heap[i] = moved
        pos[moved] = i
        _sift_down(heap, pos, k1, k2, i, n)
        _sift_up(heap, pos, k1, k2, pos[moved])
    return n


# ---- scanning a triangle ----------------------------------------------------------

@jit_inline
def scan_triangle(mesh, st, t, width, height, metric, channels):
    """Recompute triangle ``t``'s statistics, score and candidate pixel.

    ``channels`` is the image's channel count (see `codec.metrics.scan_span`).
    """
    tri, px, py, values = mesh.tri, mesh.px, mesh.py, st.values
    z, skip, stats = st.z, st.skip, st.stats
    # Element loops: a slice copy may allocate a temporary, which jit_noalloc forbids.
    for i in range(3):
        v = tri[3 * t + i]
        for c in range(z.shape[1]):
            z[i, c] = values[v, c]
        skip[i, 0], skip[i, 1] = px[v], py[v]
    x0, y0, x1, y1, x2, y2 = skip[0, 0], skip[0, 1], skip[1, 0], skip[1, 1], skip[2, 0], skip[2, 1]
    den = raster.plane_setup(x0, y0, x1, y1, x2, y2, z, st.coefs, st.dq, st.dr)
    top = min(y0, y1, y2)
    edges = raster.walk_start(x0, y0, x1, y1, x2, y2, top)
    for i in range(stats.shape[0]):
        stats[i] = 0.0
    best, cand = 0.0, -1
    for y in range(top, max(y0, y1, y2) + 1):
        lo, hi = raster.walk_span(edges, y, width, height)
        edges = raster.walk_next(edges)
        if lo > hi:
            continue
        raster.plane_at(st.coefs, den, lo, y, st.q, st.r)
        best, cand = metrics.scan_span(st.image, st.curv, metric, channels, y, lo, hi, st.q,
                                       st.r, st.dq, st.dr, den, stats, skip, st.grid[0], best,
                                       cand)
    _store_scan(st, t, cand, metric)


@jit_inline
def _store_scan(st, t, cand, metric):
    st.cand[t] = cand
    st.score[t] = metrics.score(metric, st.stats)
    st.maxabs[t] = st.stats[metrics.MAXABS]
    st.sse[t] = st.stats[metrics.SSE]


@jit_inline
def _rescan(mesh, st, n_dirty, width, height, metric, channels, track_err):
    """Rescan the ``n_dirty`` triangles on ``st.dirty`` and requeue them.

    The max-error heap is kept only when a rule needs it.
    """
    sizes, heap, heap_pos, score, maxabs = st.sizes, st.heap, st.heap_pos, st.score, st.maxabs
    eheap, eheap_pos, totals, sse = st.eheap, st.eheap_pos, st.totals, st.sse
    for i in range(n_dirty):
        t = st.dirty[i]
        st.is_dirty[t] = False
        sizes[0] = heap_remove(heap, heap_pos, score, maxabs, sizes[0], t)
        if track_err:
            sizes[1] = heap_remove(eheap, eheap_pos, maxabs, maxabs, sizes[1], t)
        totals[0] -= sse[t]
        scan_triangle(mesh, st, t, width, height, metric, channels)
        totals[0] += sse[t]
        if st.cand[t] >= 0:
            sizes[0] = heap_push(heap, heap_pos, score, maxabs, sizes[0], t)
        if track_err:
            sizes[1] = heap_push(eheap, eheap_pos, maxabs, maxabs, sizes[1], t)


@jit_noalloc
def _set_vertex_value(st, p, x, y):
    for c in range(st.values.shape[1]):
        st.values[p, c] = np.floor(st.image[y, x, c] + 0.5)


@jit_noalloc
def _start(mesh, st, width, height):
    """Triangulate the corners and queue their triangles for scanning; returns how many."""
    delaunay.init_rectangle(mesh, width, height)
    for p in range(4):
        _set_vertex_value(st, p, mesh.px[p], mesh.py[p])
    for t in range(mesh.count[1]):
        st.dirty[t] = t
    return mesh.count[1]


@jit_noalloc
def _insert_points(mesh, st, xs, ys):
    """Insert pixels ``(xs[i], ys[i])`` as vertices (none a vertex yet, all inside the
    rectangle) and queue the triangles they change; returns how many."""
    n_dirty = 0
    t = 0
    for i in range(xs.shape[0]):
        n = mesh.count[0]
        t = delaunay.locate(mesh, xs[i], ys[i], t)
        mesh.px[n], mesh.py[n] = xs[i], ys[i]
        _set_vertex_value(st, n, xs[i], ys[i])
        n_dirty = delaunay.insert(mesh, n, t, st.stack, st.dirty, st.is_dirty, n_dirty)
        mesh.count[0] = n + 1
    return n_dirty


def _make_run(metric, mono):
    """The insertion kernel for one metric, single-channel images or any.

    ``metric`` and, when ``mono``, the channel count are constants of the compiled code,
    so its inlined pixel loop keeps only the work of that metric. Built at import for
    each case; numba compiles a case when it is first run and caches it by those values.
    """
    @jit_noalloc
    def run(mesh, st, width, height, n_dirty, max_points, target_sse, target_err, pause_at):
        """Rescan the ``n_dirty`` triangles on ``st.dirty``, then insert points until a
        stop rule holds (DONE) or ``pause_at`` points (PAUSED).
        """
        channels = 1 if mono else st.q.shape[0]
        sizes = st.sizes
        track_err = target_err >= 0
        while True:
            # One call site: the scan is inlined, and compiled, once.
            _rescan(mesh, st, n_dirty, width, height, metric, channels, track_err)
            n = mesh.count[0]
            if (n >= max_points or st.totals[0] <= target_sse or sizes[0] == 0
                    or (sizes[1] > 0 and st.maxabs[st.eheap[0]] <= target_err)):
                return DONE
            if n >= pause_at:
                return PAUSED
            t = st.heap[0]
            pixel = st.cand[t]
            x, y = pixel % width, pixel // width
            mesh.px[n], mesh.py[n] = x, y
            _set_vertex_value(st, n, x, y)
            n_dirty = delaunay.insert(mesh, n, t, st.stack, st.dirty, st.is_dirty,
                                      np.int64(0))  # not a literal: one signature
            mesh.count[0] = n + 1
    return run


_RUNS = {(metric, mono): _make_run(metric, mono)
         for metric in range(len(metrics.METRICS)) for mono in (False, True)}


# ---- one-row and one-column images ------------------------------------------------

@jit_noalloc
def _scan_segment(st, pos, i, last, metric):
    """Statistics of segment ``i`` (pixels pos[i] .. pos[i+1], the end only if last)."""
    a, b = pos[i], pos[i + 1]
    st.skip[:, 1] = 0
    st.skip[0, 0], st.skip[1, 0], st.skip[2, 0] = a, b, b
    st.stats[:] = 0.0
    den = raster.line_start(st.values[i], st.values[i + 1], a, b, a, st.q, st.r, st.dq, st.dr)
    best, cand = metrics.scan_span(st.image, st.curv, metric, st.q.shape[0], 0, a,
                                   b if last else b - 1, st.q, st.r, st.dq, st.dr, den,
                                   st.stats, st.skip, st.grid[0], 0.0, -1)
    _store_scan(st, i, cand, metric)


@jit_noalloc
def _run_line(st, pos, order, n, metric, max_points, target_sse, target_err):
    """Greedy refinement on a line; ``pos``/``st.values`` sorted, ``order`` = insertion."""
    total = 0.0
    for i in range(n - 1):
        _scan_segment(st, pos, i, i == n - 2, metric)
        total += st.sse[i]
    while n < max_points:
        best = -1
        worst_err = 0.0
        for i in range(n - 1):
            worst_err = max(worst_err, st.maxabs[i])
            if st.cand[i] >= 0 and (best < 0 or st.score[i] > st.score[best] or (
                    st.score[i] == st.score[best] and st.maxabs[i] > st.maxabs[best])):
                best = i
        if best < 0 or total <= target_sse or worst_err <= target_err:
            break
        x = st.cand[best]
        for j in range(n - 1, best, -1):  # open slot best + 1
            pos[j + 1] = pos[j]
            for c in range(st.values.shape[1]):
                st.values[j + 1, c] = st.values[j, c]
            st.cand[j + 1], st.score[j + 1] = st.cand[j], st.score[j]
            st.maxabs[j + 1], st.sse[j + 1] = st.maxabs[j], st.sse[j]
        pos[best + 1] = x
        _set_vertex_value(st, best + 1, x, 0)
        order[n] = x
        n += 1
        total -= st.sse[best]
        for i in (best, best + 1):
            _scan_segment(st, pos, i, i == n - 2, metric)
            total += st.sse[i]
    st.totals[0] = total
    return n


# ---- public API -------------------------------------------------------------------

@dataclass
class Refinement:
    """Result of `refine`.

    Attributes
    ----------
    points : ndarray of int64, shape (n, 2)
        Vertex ``(x, y)`` positions in insertion order (corners first).
    values : ndarray of int64, shape (n, channels)
        Vertex values (image rounded half up, coded value domain).
    triangles : ndarray of int32, shape (m, 3)
        Indices into ``points`` (empty for one-row or one-column images).
    sse : float
        Sum of squared errors of the drawn planes over all pixels and channels.
    max_error : float
        Largest per-pixel error norm.
    """
    points: np.ndarray
    values: np.ndarray
    triangles: np.ndarray
    sse: float
    max_error: float


def point_budget(n_pixels, points=None, density=None):
    """The most points a count and a fraction of the pixels allow (all pixels if neither)."""
    budget = n_pixels
    if points is not None:
        budget = min(budget, int(points))
    if density is not None:
        budget = min(budget, max(1, int(round(density * n_pixels))))
    return budget


class Refiner:
    """Resumable refinement of one image; see `refine` for the parameters."""

    def __init__(self, image, metric="SVS", grid=1):
        self.image = image3(image)
        self.metric = metric_id(metric)
        if int(grid) != grid or grid < 1:
            raise ValueError(f"grid must be a positive integer, got {grid}")
        self.grid = int(grid)
        height, width, channels = self.image.shape
        delaunay.check_size(width, height)
        self.width, self.height = width, height
        self.curv = (metrics.curvature(self.image) if metrics.uses_curvature(self.metric)
                     else np.ones((1, 1)))
        self.line = width == 1 or height == 1
        if self.line:
            self._start_line()
        else:
            self._run = _RUNS[self.metric, channels == 1]
            self.mesh = delaunay.empty_mesh(1024)
            self.state = self._new_state(1024)
            n_dirty = _start(self.mesh, self.state, width, height)
            # A max-error target (0) keeps the max-error heap: it must start complete.
            self._run(self.mesh, self.state, width, height, n_dirty, 4, -1.0, 0.0, 4)

    def _new_state(self, capacity):
        channels = self.image.shape[2]
        n_tri = 2 * capacity
        return State(
            image=self.image, curv=self.curv,
            values=np.zeros((capacity, channels), np.int64),
            # per triangle: its scan, and its place in the two heaps
            cand=np.full(n_tri, -1, np.int64), score=np.zeros(n_tri),
            maxabs=np.zeros(n_tri), sse=np.zeros(n_tri),
            heap=np.zeros(n_tri, np.int32), heap_pos=np.full(n_tri, -1, np.int32),
            eheap=np.zeros(n_tri, np.int32), eheap_pos=np.full(n_tri, -1, np.int32),
            # the triangles an insertion changed, and the flips' scratch
            dirty=np.zeros(n_tri, np.int64), is_dirty=np.zeros(n_tri, np.bool_),
            stack=np.zeros(n_tri, np.int64),
            totals=np.zeros(1), sizes=np.zeros(2, np.int64),
            # one triangle's scan: vertex values and positions, planes, statistics
            z=np.zeros((3, channels), np.int64), skip=np.zeros((3, 2), np.int64),
            q=np.zeros(channels, np.int64), r=np.zeros(channels, np.int64),
            dq=np.zeros(channels, np.int64), dr=np.zeros(channels, np.int64),
            stats=np.zeros(metrics.SUM + channels), coefs=np.zeros((3, channels), np.int64),
            grid=np.array([self.grid], np.int64))

    def _grow(self, capacity):
        old, mesh = self.state, self.mesh
        new = self._new_state(capacity)
        n, m = int(mesh.count[0]), int(mesh.count[1])
        new.values[:n] = old.values[:n]
        for name in ("cand", "score", "maxabs", "sse", "heap", "heap_pos", "eheap",
                     "eheap_pos"):
            getattr(new, name)[:m] = getattr(old, name)[:m]
        new.totals[:] = old.totals
        new.sizes[:] = old.sizes
        self.state = new
        self.mesh = delaunay.grow_mesh(mesh, capacity)

    def _start_line(self):
        length = max(self.width, self.height)
        line = self.image.reshape(1, length, -1)
        self.state = self._new_state(length)._replace(image=line, curv=self.curv.reshape(1, -1)
                                                      if self.curv.size > 1 else self.curv)
        pos = np.zeros(length, np.int64)
        self.order = np.zeros(length, np.int64)
        n = 1
        if length > 1:
            pos[1] = length - 1
            self.order[1] = length - 1
            n = 2
        for i in range(n):
            _set_vertex_value(self.state, i, pos[i], 0)
        self.pos, self.n_line = pos, n

    @property
    def n_points(self):
        return self.n_line if self.line else int(self.mesh.count[0])

    def run(self, max_points, target_sse=-1.0, target_err=-1.0, progress=None):
        """Insert points until ``max_points``, ``sse <= target_sse`` or error <= target."""
        if self.line:
            self.n_line = _run_line(self.state, self.pos, self.order, self.n_line, self.metric,
                                    max_points, target_sse, target_err)
            return
        while True:
            capacity = len(self.mesh.px)
            pause = min(capacity, self.n_points + max(4096, self.n_points // 4))
            status = self._run(self.mesh, self.state, self.width, self.height, 0, max_points,
                               target_sse, target_err, pause)
            if progress is not None:
                progress(self.n_points)
            if status == DONE:
                return
            if self.n_points >= capacity:
                self._grow(min(2 * capacity, self.width * self.height))

    def insert(self, points):
        """Make the pixels ``points`` (``(k, 2)`` of ``x, y``) vertices now, before
        refinement goes on: vertices chosen elsewhere, such as the shared borders of
        tiles (`codec.tiles`). Their values are the image's, as for any vertex.

        Raises
        ------
        ValueError
            On a one-row or one-column image, or for a point outside the image, repeated,
            or already a vertex.
        """
        pts = np.asarray(points, np.int64).reshape(-1, 2)
        if self.line:
            raise ValueError("insert needs an image of at least 2x2 pixels")
        x, y = pts[:, 0], pts[:, 1]
        if ((x < 0) | (x >= self.width) | (y < 0) | (y >= self.height)).any():
            raise ValueError("a point to insert is outside the image")
        pixel = y * self.width + x
        taken = delaunay.mesh_points(self.mesh) @ np.array([1, self.width])
        if len(np.unique(pixel)) < len(pixel) or np.isin(pixel, taken).any():
            raise ValueError("a point to insert is repeated or already a vertex")
        need = self.n_points + len(pts)
        if need > len(self.mesh.px):
            self._grow(max(need, 2 * len(self.mesh.px)))
        n_dirty = _insert_points(self.mesh, self.state, x.copy(), y.copy())
        # rescan what changed, keeping the max-error heap complete (target 0)
        self._run(self.mesh, self.state, self.width, self.height, n_dirty, self.n_points,
                  -1.0, 0.0, self.n_points)

    def result(self):
        """The current mesh as a `Refinement`."""
        if self.line:
            n = self.n_line
            order = self.order[:n]
            rank = np.searchsorted(self.pos[:n], order)
            xy = np.zeros((n, 2), np.int64)
            xy[:, 0 if self.height == 1 else 1] = order
            errs = self.state.maxabs[:max(n - 1, 0)]
            return Refinement(xy, self.state.values[rank].copy(), np.zeros((0, 3), np.int32),
                              float(self.state.totals[0]),
                              float(errs.max()) if len(errs) else 0.0)
        n = self.n_points
        m = int(self.mesh.count[1])
        return Refinement(delaunay.mesh_points(self.mesh), self.state.values[:n].copy(),
                          delaunay.mesh_triangles(self.mesh), float(self.state.totals[0]),
                          float(self.state.maxabs[:m].max()))


def refine(image, metric="SVS", *, points=None, density=None, rmse=None, psnr=None,
           max_error=None, peak=None, grid=1, progress=None):
    """Choose mesh points by greedy refinement.

    Parameters
    ----------
    image : array_like, shape (h, w) or (h, w, channels)
        Integer or float samples in the coded value domain (|v| < 2**31).
    metric : str
        One of `codec.metrics.METRICS`.
    points, density : int, float, optional
        Stop at this many points (corners included) or this fraction of the pixels.
    rmse, psnr, max_error : float, optional
        Stop as soon as the drawn planes reach this RMSE (over all samples), PSNR (with
        ``peak``, default from the dtype) or largest per-pixel error norm.
    grid : int
        New points only at pixels whose coordinates are multiples of ``grid`` (the
        corners aside): coarser positions, cheaper to code at low rates.
    progress : callable, optional
        Called now and then with the number of points so far.

    Returns
    -------
    Refinement
        Stops at the first point count where any rule holds, or when no pixel is left
        with an error.
    """
    targets.validate(points, density, rmse, psnr, max_error)
    refiner = Refiner(image, metric, grid)
    height, width, channels = refiner.image.shape
    if psnr is not None and peak is None:
        peak = targets.peak(np.asarray(image).dtype, image)
    # stop rules, not targets: the first that holds ends the refinement (`codec.targets`)
    target_sse, target_err = targets.coded_stops(
        targets.first_stop_rmse(rmse, psnr, peak), max_error, 1.0, width * height * channels)
    refiner.run(point_budget(width * height, points, density), target_sse, target_err,
                progress)
    return refiner.result()
