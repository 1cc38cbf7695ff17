"""A mesh that grows level by level, as both the encoder and the decoder build it.

It holds the points received so far and answers the two questions the bitstream needs:
what the mesh of the earlier levels predicts at new points, and what image it draws.
One-row and one-column images are lines of points joined in order.
"""
import numpy as np

from . import delaunay, raster
from .format import corners


class ProgressiveMesh:
    """Points and integer values of a ``width x height`` image with ``channels``."""

    def __init__(self, width, height, channels, capacity):
        self.width, self.height, self.channels = width, height, channels
        self.line = width == 1 or height == 1
        self.values = np.zeros((max(capacity, 4), channels), np.int64)
        self.xy = np.zeros((max(capacity, 4), 2), np.int64)
        self.n = 0
        if not self.line:
            self.mesh = delaunay.empty_mesh(capacity)
            delaunay.init_rectangle(self.mesh, width, height)

    def predict(self, xy):
        """Values the current mesh draws at ``xy``; zeros before the corners arrive."""
        xy = np.asarray(xy, np.int64).reshape(-1, 2)
        if self.n == 0:
            return np.zeros((len(xy), self.channels), np.int64)
        if self.line:
            axis = 0 if self.height == 1 else 1
            if self.n == 1:
                return np.repeat(self.values[:1], len(xy), axis=0)
            pos = self.xy[:self.n, axis]
            order = np.argsort(pos, kind="stable")
            return raster.line_values_at(pos[order], self.values[:self.n][order], xy[:, axis])
        return raster.plane_values_at(self.mesh, self.values[:self.n], xy)

    def add(self, xy, values):
        """Add a level's points; the first level must be exactly the corners.

        Raises ``ValueError`` for repeated or misplaced points.
        """
        xy = np.asarray(xy, np.int64).reshape(-1, 2)
        k = len(xy)
        if self.n + k > len(self.xy):
            raise ValueError("more points than the mesh was sized for")
        if self.n == 0:
            expected = {tuple(p) for p in corners(self.width, self.height)}
            if {tuple(p) for p in xy} != expected or k != len(expected):
                raise ValueError("the first level must be the image corners")
        elif not self.line:
            delaunay.add_points(self.mesh, xy)
        elif len(np.unique(np.concatenate([self.positions(), xy[:, self._axis]]))) != \
                self.n + k:
            raise ValueError("duplicate point")
        if self.n == 0 and not self.line:
            # corners are already in the Delaunay mesh, in corner order
            order = [corners(self.width, self.height).index(tuple(p)) for p in xy]
            xy, values = xy[np.argsort(order)], np.asarray(values)[np.argsort(order)]
        self.xy[self.n:self.n + k] = xy
        self.values[self.n:self.n + k] = values
        self.n += k

    @property
    def _axis(self):
        return 0 if self.height == 1 else 1

    def positions(self):
        return self.xy[:self.n, self._axis]

    def draw(self):
        """The coded image the points draw, int64 (height, width, channels)."""
        if self.line:
            return raster.rasterize_line(self.xy[:self.n], self.values[:self.n], self.width,
                                         self.height)
        return raster.rasterize(self.xy[:self.n], self.values[:self.n], self.triangles(),
                                self.width, self.height)

    def triangles(self):
        """Triangles as indices into the points in arrival order (corners first)."""
        if self.line:
            return np.zeros((0, 3), np.int32)
        return delaunay.mesh_triangles(self.mesh)
