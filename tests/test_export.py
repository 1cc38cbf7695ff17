"""Mesh export: every format read back by a reader that is not ours."""
import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

meshio = pytest.importorskip("meshio")
pygltflib = pytest.importorskip("pygltflib")
trimesh = pytest.importorskip("trimesh")
terrain_reader = pytest.importorskip("quantized_mesh_tile.terrain")

import codec  # noqa: E402
from codec.export import build_mesh, write_mesh  # noqa: E402
from codec.metadata import MODEL_GEOGRAPHIC, MODEL_PROJECTED, Georef, georef_chunk  # noqa: E402

DATA = Path(__file__).parent / "data"
DEM = np.load(DATA / "jacksboro-dem-48.npy")
UTM = Georef((30.0, 0.0, 600000.0, 0.0, -30.0, 3680000.0), epsg=32614, model=MODEL_PROJECTED)


@pytest.fixture(scope="module")
def dem_file():
    return codec.encode(DEM, max_error=5)


@pytest.fixture(scope="module")
def rgb_file():
    rgb = np.asarray(Image.open(DATA / "astronaut-rgb-64.png").convert("RGB"))
    return codec.encode(rgb, density=0.05, effort=0)


def test_mesh_in_pixels_is_the_decoded_mesh(dem_file):
    points, values, triangles = codec.decode_mesh(dem_file)
    mesh = build_mesh(dem_file, z_scale=2.0)
    np.testing.assert_array_equal(mesh.vertices[:, 0], points[:, 0])
    np.testing.assert_array_equal(mesh.vertices[:, 1], 47 - points[:, 1])
    np.testing.assert_array_equal(mesh.vertices[:, 2], 2.0 * values[:, 0])
    assert {tuple(sorted(t)) for t in mesh.faces} == {tuple(sorted(t)) for t in triangles}
    assert mesh.colors is None


def test_georeferenced_from_the_files_own_chunk(dem_file):
    with_georef = codec.encode(DEM, max_error=5, chunks=[georef_chunk(UTM)])
    mesh = build_mesh(with_georef)
    points = codec.decode_mesh(with_georef)[0]
    np.testing.assert_allclose(mesh.vertices[:, 0], 600000 + 30 * (points[:, 0] + 0.5))
    np.testing.assert_allclose(mesh.vertices[:, 1], 3680000 - 30 * (points[:, 1] + 0.5))
    assert mesh.georef == UTM
    assert build_mesh(with_georef, pixels=True).georef is None
    # a transform given overrides the file's; a file without one is in pixels
    assert build_mesh(dem_file, transform=UTM.transform).vertices[:, 0].min() == 600015


@pytest.mark.parametrize("georef", [None, UTM])
def test_every_triangle_faces_up(tmp_path, dem_file, georef):
    for suffix in (".obj", ".ply", ".stl"):
        path = tmp_path / f"x{suffix}"
        write_mesh(dem_file, path, transform=georef)
        loaded = trimesh.load(path, process=False)
        assert len(loaded.faces) == len(codec.decode_mesh(dem_file)[2])
        assert (loaded.face_normals[:, 2] > 0).all()


def test_obj_and_ply_read_back_by_meshio(tmp_path, dem_file, rgb_file):
    for data in (dem_file, rgb_file):
        mesh = build_mesh(data, transform=UTM, z_scale=1.0)
        for suffix in (".obj", ".ply"):
            path = tmp_path / f"x{suffix}"
            write_mesh(data, path, transform=UTM, z_scale=1.0)
            back = meshio.read(path)
            # georeferenced coordinates keep double precision (text and float64 PLY)
            np.testing.assert_allclose(back.points[:, :3], mesh.vertices, rtol=0, atol=1e-6)
            np.testing.assert_array_equal(back.cells_dict["triangle"], mesh.faces)
            if mesh.colors is not None and suffix == ".ply":
                colors = np.stack([back.point_data[c] for c in ("red", "green", "blue")], 1)
                colors = colors.view(np.uint8)  # meshio reads PLY's uchar as int8
                np.testing.assert_array_equal(colors, mesh.colors)
    rgb = build_mesh(rgb_file)
    points, values, _ = codec.decode_mesh(rgb_file)
    np.testing.assert_array_equal(rgb.colors, values)  # 8-bit colours as decoded
    assert (rgb.vertices[:, 2] == 0).all()  # colour images are flat by default


def test_stl_read_back_by_meshio(tmp_path, dem_file):
    path = tmp_path / "x.stl"
    write_mesh(dem_file, path)
    back = meshio.read(path)
    mesh = build_mesh(dem_file)
    got = back.points[back.cells_dict["triangle"]]
    np.testing.assert_allclose(got, mesh.vertices[mesh.faces], atol=1e-4)


def test_glb_read_back_by_pygltflib(tmp_path, rgb_file):
    path = tmp_path / "x.glb"
    mesh = build_mesh(rgb_file, transform=UTM, z_scale=0.5)
    write_mesh(rgb_file, path, transform=UTM, z_scale=0.5)
    gltf = pygltflib.GLTF2().load(path)
    blob = gltf.binary_blob()

    def accessor(index):
        acc = gltf.accessors[index]
        view = gltf.bufferViews[acc.bufferView]
        dtype = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[
            acc.componentType]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc.type]
        start = (view.byteOffset or 0) + (acc.byteOffset or 0)
        return np.frombuffer(blob, dtype, acc.count * width, start).reshape(acc.count, width)

    (node_index,) = gltf.scenes[gltf.scene].nodes
    node = gltf.nodes[node_index]
    primitive = gltf.meshes[node.mesh].primitives[0]
    assert primitive.mode == pygltflib.TRIANGLES
    local = accessor(primitive.attributes.POSITION).astype(np.float64)
    matrix = np.array(node.matrix).reshape(4, 4).T  # glTF stores it column by column
    world = (matrix @ np.column_stack([local, np.ones(len(local))]).T).T[:, :3]
    # y up: glTF's (x, y, z) is the mesh's (x, z, -y); float32 around the centre
    np.testing.assert_allclose(world, mesh.vertices[:, [0, 2, 1]] * [1, 1, -1], atol=0.02)
    faces = accessor(primitive.indices).reshape(-1, 3)
    np.testing.assert_array_equal(faces, mesh.faces)
    colors = accessor(primitive.attributes.COLOR_0)
    np.testing.assert_array_equal(colors[:, :3], mesh.colors)
    assert (trimesh.load(path, force="mesh", process=False).face_normals[:, 1] > 0).all()


def test_quantized_mesh_tile_with_edge_lists(tmp_path, dem_file):
    west, north, step = -98.2, 33.3, 0.001  # a tile in degrees, 48 x 48 samples
    lonlat = Georef((step, 0, west - step / 2, 0, -step, north + step / 2), epsg=4326,
                    model=MODEL_GEOGRAPHIC)
    mesh = build_mesh(dem_file, transform=lonlat)
    path = tmp_path / "0.terrain"
    write_mesh(dem_file, path, transform=lonlat)
    east, south = west + 47 * step, north - 47 * step
    tile = terrain_reader.TerrainTile(west=west, south=south, east=east, north=north)
    tile.fromBytesIO(io.BytesIO(path.read_bytes()))
    coords = np.array(tile.getVerticesCoordinates())
    assert len(coords) == len(mesh.vertices)
    # the tile has the mesh's vertices in another order: match them by their pixel
    pixel = np.rint(np.column_stack([(coords[:, 0] - west) / step,
                                     (north - coords[:, 1]) / step])).astype(int)
    index = {tuple(p): i for i, p in enumerate(mesh.pixels)}
    which = np.array([index[tuple(p)] for p in pixel])
    assert sorted(which) == list(range(len(mesh.vertices)))
    np.testing.assert_allclose(coords[:, :2], mesh.vertices[which, :2], atol=step / 100)
    span = DEM.max() - DEM.min()
    np.testing.assert_allclose(coords[:, 2], mesh.vertices[which, 2], atol=span / 32767 + 1e-3)
    np.testing.assert_array_equal(which[np.array(tile.indices).reshape(-1, 3)], mesh.faces)
    for listed, expected in zip((tile.westI, tile.southI, tile.eastI, tile.northI),
                                mesh.edges()):
        assert sorted(which[listed]) == sorted(expected) and len(expected) >= 2
    assert set(mesh.pixels[which[tile.westI], 0]) == {0}  # west: the first column


def test_bad_requests_are_clear_errors(tmp_path, dem_file):
    with pytest.raises(ValueError, match="unknown mesh format"):
        write_mesh(dem_file, tmp_path / "x.fbx")
    with pytest.raises(ValueError, match="needs longitude/latitude"):
        write_mesh(dem_file, tmp_path / "x.terrain")
    with pytest.raises(ValueError, match="EPSG:4326"):
        write_mesh(dem_file, tmp_path / "x.terrain", transform=UTM)
    with pytest.raises(ValueError, match="no triangles"):
        write_mesh(codec.encode(np.arange(10, dtype=np.uint8)[None]), tmp_path / "x.obj")
    assert not list(tmp_path.iterdir())  # nothing half-written
