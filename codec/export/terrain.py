"""Cesium quantized-mesh 1.0 terrain tiles, through the quantized-mesh-encoder package.

A tile's vertices are longitude, latitude (degrees) and height (metres), so the mesh must
be georeferenced in a geographic CRS with an axis-aligned transform: a `Georef` with
``epsg=4326`` or model `MODEL_GEOGRAPHIC`, or a transform given with no CRS (taken to be
degrees). The tile spans the centres of the image's corner pixels: for tiles that join,
neighbouring images share their border rows and columns. The encoder lists the vertices
on each border (west, south, east, north), which clients use to hang skirts that hide
the cracks between tiles of different levels of detail.
"""
import io

import numpy as np

from ..metadata import MODEL_GEOGRAPHIC, MODEL_UNKNOWN


def quantized_mesh_bytes(mesh):
    """The quantized-mesh tile of a georeferenced `codec.export.Mesh`."""
    import quantized_mesh_encoder
    georef = mesh.georef
    if georef is None:
        raise ValueError("a quantized-mesh tile needs longitude/latitude coordinates: give "
                         "the transform to degrees (or encode a georeferenced file)")
    if georef.model not in (MODEL_GEOGRAPHIC, MODEL_UNKNOWN) or georef.epsg not in (None,
                                                                                   4326):
        raise ValueError(f"a quantized-mesh tile needs EPSG:4326 longitude/latitude, not "
                         f"EPSG:{georef.epsg}: reproject the grid first")
    a, b, _, d, e, _ = georef.transform
    if b != 0 or d != 0:
        raise ValueError("a quantized-mesh tile needs a north-up transform (b = d = 0)")
    # the encoder works in float32: bounds in float32 too, so that the border vertices
    # quantize to exactly 0 and 32767 and land in its edge lists
    positions = mesh.vertices.astype(np.float32)
    lon, lat = positions[:, 0], positions[:, 1]
    if np.abs(lon).max() > 180 or np.abs(lat).max() > 90:
        raise ValueError("coordinates outside longitude -180..180, latitude -90..90: the "
                         "transform is not to degrees")
    bounds = (float(lon.min()), float(lat.min()), float(lon.max()), float(lat.max()))
    # the format's high-water-mark index code needs the vertices in the order the
    # triangles first use them (the encoder does not reorder them)
    flat = mesh.faces.ravel()
    _, first = np.unique(flat, return_index=True)
    order = flat[np.sort(first)]
    renumber = np.empty(len(positions), np.int64)
    renumber[order] = np.arange(len(order))
    out = io.BytesIO()
    quantized_mesh_encoder.encode(out, positions[order], renumber[mesh.faces].astype(np.uint32),
                                  bounds=bounds)
    return out.getvalue()
