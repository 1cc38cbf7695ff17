"""The mesh of a .tri file for 3D and terrain tools: OBJ, PLY, STL, glTF (GLB), Cesium
quantized-mesh.

`build_mesh` turns a file into a `Mesh` (vertices, triangles, colours); `write_mesh` writes
one in the format of the path's extension::

    from codec.export import write_mesh
    write_mesh(open("dem.tri", "rb").read(), "dem.glb", z_scale=2.0)

Vertices are the pixels the file stores, at their decoded values. Coordinates are right-
handed with z up and triangles counter-clockwise seen from above: in pixels, ``x`` is the
column and ``y`` is ``height - 1 - row`` (the picture upright); georeferenced, ``(x, y)``
are the CRS coordinates of the pixel centres (`codec.metadata.Georef`). The height is the
sample value times ``z_scale``; colour images get per-vertex colours and a flat mesh
unless ``z_scale`` is given (the height is then their luma).

OBJ, PLY and STL are written here (PLY in binary with float64 coordinates, STL in binary:
float32, so large georeferenced coordinates lose precision there); GLB through trimesh;
quantized-mesh by `codec.export.terrain`. trimesh is the ``mesh`` extra.
"""
from typing import TYPE_CHECKING

from .._lazy import lazy_names

if TYPE_CHECKING:
    from .formats import FORMATS, write_mesh
    from .geometry import Mesh, build_mesh

__all__ = ["FORMATS", "Mesh", "build_mesh", "write_mesh"]

# imported when first used: `codec.export.terrain`, which the terrain layers use alone,
# then runs neither the writers (nor Pillow) nor the decoder
__getattr__ = lazy_names(__name__, {"FORMATS": "formats", "write_mesh": "formats",
                                    "Mesh": "geometry", "build_mesh": "geometry"})
