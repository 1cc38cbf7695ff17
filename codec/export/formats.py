"""Mesh file formats: `write_mesh` and the writer of each format (bytes out)."""
import io
import os

import numpy as np

from ..io import write_bytes
from .geometry import build_mesh

# glTF is y up: (x, y, z) with z up becomes (x, z, -y), a rotation (winding kept)
_Z_UP_TO_Y_UP = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])


def obj_bytes(mesh):
    """Wavefront OBJ: ``v x y z [r g b]`` (colours 0..1, the common extension), ``f``."""
    out = io.StringIO()
    out.write(f"# .tri mesh: {len(mesh.vertices)} vertices, {len(mesh.faces)} triangles\n")
    columns = mesh.vertices if mesh.colors is None else np.column_stack(
        [mesh.vertices, mesh.colors / 255.0])
    np.savetxt(out, columns, fmt="v" + " %.15g" * columns.shape[1])
    np.savetxt(out, mesh.faces + 1, fmt="f %d %d %d")
    return out.getvalue().encode("ascii")


def ply_bytes(mesh):
    """Binary little-endian PLY: float64 ``x y z``, uchar ``red green blue``, int faces."""
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    if mesh.colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    vertices = np.empty(len(mesh.vertices), fields)
    for i, axis in enumerate("xyz"):
        vertices[axis] = mesh.vertices[:, i]
    if mesh.colors is not None:
        for i, channel in enumerate(("red", "green", "blue")):
            vertices[channel] = mesh.colors[:, i]
    faces = np.empty(len(mesh.faces), [("n", "u1"), ("v", "<i4", (3,))])
    faces["n"], faces["v"] = 3, mesh.faces
    types = {"<f8": "double", "u1": "uchar"}
    header = ["ply", "format binary_little_endian 1.0", "comment written by tri-codec",
              f"element vertex {len(vertices)}"]
    header += [f"property {types[kind]} {name}" for name, kind in fields]
    header += [f"element face {len(faces)}", "property list uchar int vertex_indices",
               "end_header"]
    return ("\n".join(header) + "\n").encode("ascii") + vertices.tobytes() + faces.tobytes()


def stl_bytes(mesh):
    """Binary STL: an 80-byte header, the count, then normal and corners per triangle."""
    corners = mesh.vertices[mesh.faces]  # (m, 3, 3)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    records = np.zeros(len(mesh.faces), [("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)),
                                         ("attributes", "<u2")])
    records["normal"] = normals / np.where(lengths > 0, lengths, 1)
    records["corners"] = corners
    head = b"binary STL written by tri-codec".ljust(80, b" ")
    return head + np.uint32(len(records)).tobytes() + records.tobytes()


def glb_bytes(mesh):
    """Binary glTF 2.0 through trimesh, with per-vertex colours (``COLOR_0``).

    The vertices are stored (float32) relative to the centre of their bounding box; the
    node's matrix (JSON numbers, double precision) moves them back and turns the mesh y
    up, as glTF wants, so that georeferenced coordinates keep their precision.
    """
    import trimesh
    origin = (mesh.vertices.min(axis=0) + mesh.vertices.max(axis=0)) / 2
    local = trimesh.Trimesh(mesh.vertices - origin, mesh.faces, vertex_colors=mesh.colors,
                            process=False)
    move = np.eye(4)
    move[:3, 3] = origin
    scene = trimesh.Scene()
    scene.add_geometry(local, node_name="tri", transform=_Z_UP_TO_Y_UP @ move)
    return scene.export(file_type="glb")


def terrain_bytes(mesh):
    """Cesium quantized-mesh 1.0 (`codec.export.terrain`)."""
    from .terrain import quantized_mesh_bytes
    return quantized_mesh_bytes(mesh)


FORMATS = {".obj": obj_bytes, ".ply": ply_bytes, ".stl": stl_bytes, ".glb": glb_bytes,
           ".terrain": terrain_bytes}


def write_mesh(data, path, format=None, **options):
    """Write the mesh of .tri bytes ``data`` to ``path`` (``-``: stdout).

    Parameters
    ----------
    data : bytes
        A .tri file.
    path : str or path
        The output; written whole or not at all.
    format : str, optional
        ``obj``, ``ply``, ``stl``, ``glb`` or ``terrain`` (quantized-mesh); by default the
        extension of ``path``.
    **options
        `codec.export.build_mesh`'s: ``transform``, ``pixels``, ``z_scale``, ``level``.
    """
    suffix = "." + format.lower().lstrip(".") if format else os.path.splitext(str(path))[1]
    writer = FORMATS.get(suffix.lower())
    if writer is None:
        raise ValueError(f"unknown mesh format {suffix!r}; use one of "
                         f"{', '.join(f[1:] for f in FORMATS)}")
    write_bytes(str(path), writer(build_mesh(data, **options)))
