"""A mesh that grows level by level, as both the encoder and the decoder build it.

It holds the points received so far and answers the two questions the bitstream needs:
what the mesh of the earlier levels predicts at new points (the exact plane, or segment,
value at each: `plane_values_at`, `line_values_at`), and what image it draws.
One-row and one-column images are lines of points joined in order.
"""
import numpy as np

from . import delaunay, raster
from ._jit import jit
from .delaunay import locate
from .format import corners
from .raster import line_start, plane_start


class ProgressiveMesh:
    """Points and integer values of a ``width x height`` image with ``channels``.

    Storage grows with the points added (never sized from a count read in a file).
    """

    def __init__(self, width, height, channels, capacity=16):
        self.width, self.height, self.channels = width, height, channels
        self.line = width == 1 or height == 1
        capacity = max(int(capacity), 4)
        self.values = np.zeros((capacity, channels), np.int64)
        self.xy = np.zeros((capacity, 2), np.int64)
        self.n = 0
        if not self.line:
            self.triangulation = delaunay.empty_mesh(capacity)
            delaunay.init_rectangle(self.triangulation, width, height)

    def _reserve(self, k):
        """Room for ``k`` more points: capacity doubles, so growth costs O(1) a point."""
        need = self.n + k
        if need <= len(self.xy):
            return
        capacity = max(need, 2 * len(self.xy))
        for name in ("xy", "values"):
            old = getattr(self, name)
            new = np.zeros((capacity, old.shape[1]), np.int64)
            new[:self.n] = old[:self.n]
            setattr(self, name, new)
        if not self.line:
            self.triangulation = delaunay.grow_mesh(self.triangulation, capacity)

    def with_points(self, xy, values):
        """This mesh plus the points ``xy`` with ``values``, as a new mesh (this one is
        kept as it is: the part of a level received so far is drawn, not yet added).

        Raises ``ValueError`` as `add` does."""
        if not len(xy):
            return self
        other = ProgressiveMesh(self.width, self.height, self.channels, self.n + len(xy))
        other.xy[:self.n], other.values[:self.n] = self.xy[:self.n], self.values[:self.n]
        other.n = self.n
        if not self.line:
            other.triangulation = delaunay.grow_mesh(self.triangulation, self.n + len(xy))
        other.add(xy, values)
        return other

    def predict(self, xy):
        """Values the current mesh draws at ``xy``; zeros before the corners arrive."""
        xy = np.asarray(xy, np.int64).reshape(-1, 2)
        if self.n == 0:
            return np.zeros((len(xy), self.channels), np.int64)
        if self.line:
            if self.n == 1:
                return np.repeat(self.values[:1], len(xy), axis=0)
            pos, values = self._line()
            return line_values_at(pos, values, xy[:, self._axis])
        return plane_values_at(self.triangulation, self.values[:self.n], xy)

    def add(self, xy, values):
        """Add a level's points; the first level must be exactly the corners.

        Raises ``ValueError`` for repeated or misplaced points.
        """
        xy = np.asarray(xy, np.int64).reshape(-1, 2)
        values = np.asarray(values, np.int64).reshape(-1, self.channels)
        k = len(xy)
        self._reserve(k)
        if self.n == 0:
            expected = corners(self.width, self.height)
            order = np.argsort([expected.index(tuple(p)) if tuple(p) in expected else -1
                                for p in xy], kind="stable")
            xy, values = xy[order], values[order]
            if [tuple(p) for p in xy] != expected:
                raise ValueError("the first level must be the image corners")
        elif not self.line:
            delaunay.add_points(self.triangulation, xy)
        elif len(np.unique(np.concatenate([self.positions(), xy[:, self._axis]]))) != \
                self.n + k:
            raise ValueError("duplicate point")
        self.xy[self.n:self.n + k] = xy
        self.values[self.n:self.n + k] = values
        self.n += k

    @property
    def _axis(self):
        return 0 if self.height == 1 else 1

    def positions(self):
        return self.xy[:self.n, self._axis]

    def _line(self):
        """Positions along the line and their values, sorted."""
        pos = self.positions()
        order = np.argsort(pos, kind="stable")
        return pos[order], self.values[:self.n][order]

    def draw(self, size=None, quantizer=None):
        """The picture the points draw at ``size`` ((height, width), default the coded
        size; spec section 9): int64 coded values (height, width, channels), or with a
        `codec.quantize.Quantizer` its samples, (height, width) for one channel.

        Samples are drawn band by band and turned into the sample type as each band is
        done: the cost is the picture plus a band, never an int64 picture beside it.
        """
        mesh = (self.xy[:self.n], self.values[:self.n],
                None if self.line else self.triangles(), self.width, self.height, size)
        if quantizer is None:
            return raster.rasterize(*mesh)
        height, width = raster.target_size(self.width, self.height, size=size)
        out = np.empty((height, width, self.channels), quantizer.dtype)
        for row, band in raster.draw_bands(*mesh):
            quantizer.inverse_into(band, out[row:row + len(band)])
        return out if self.channels > 1 else out[:, :, 0]

    def triangles(self):
        """Triangles as indices into the points in arrival order (corners first)."""
        if self.line:
            return np.zeros((0, 3), np.int32)
        return delaunay.mesh_triangles(self.triangulation)


@jit
def _plane_values_at(triangulation, values, xs, ys, out):
    """Plane value of the triangle holding each point (any one if on an edge)."""
    channels = values.shape[1]
    tri, px, py = triangulation.tri, triangulation.px, triangulation.py
    z = np.empty((3, channels), np.int64)
    q = np.empty(channels, np.int64)
    r = np.empty(channels, np.int64)
    dq = np.empty(channels, np.int64)
    dr = np.empty(channels, np.int64)
    t = 0
    for i in range(xs.shape[0]):
        t = locate(triangulation, xs[i], ys[i], t)
        if t < 0:
            return False
        a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
        z[0, :] = values[a]
        z[1, :] = values[b]
        z[2, :] = values[c]
        plane_start(px[a], py[a], px[b], py[b], px[c], py[c], z, xs[i], ys[i], q, r, dq, dr)
        out[i, :] = q
    return True


@jit
def _line_values_at(pos, vals, xs, out):
    """Segment value at each ``xs`` between the sorted positions ``pos``."""
    channels = vals.shape[1]
    q = np.empty(channels, np.int64)
    r = np.empty(channels, np.int64)
    dq = np.empty(channels, np.int64)
    dr = np.empty(channels, np.int64)
    for i in range(xs.shape[0]):
        j = min(max(np.searchsorted(pos, xs[i]) - 1, 0), pos.shape[0] - 2)
        line_start(vals[j], vals[j + 1], pos[j], pos[j + 1], xs[i], q, r, dq, dr)
        out[i, :] = q


def plane_values_at(triangulation, values, xy):
    """Values a `codec.delaunay.Triangulation` with vertex ``values`` draws at the pixels
    ``xy`` (n, 2): the exact rounded planes (spec section 9)."""
    xy = np.asarray(xy, np.int64).reshape(-1, 2)
    out = np.empty((len(xy), values.shape[1]), np.int64)
    if not _plane_values_at(triangulation, np.asarray(values, np.int64), xy[:, 0].copy(),
                            xy[:, 1].copy(), out):
        raise ValueError("point outside the mesh")
    return out


def line_values_at(pos, values, xs):
    """Values a one-row/one-column image draws at positions ``xs`` (pos sorted, >= 2)."""
    xs = np.asarray(xs, np.int64)
    out = np.empty((len(xs), values.shape[1]), np.int64)
    _line_values_at(np.asarray(pos, np.int64), np.asarray(values, np.int64), xs, out)
    return out
