from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numba
import numpy as np
import pytest
from PIL import Image

import naive
from codec import delaunay, fit, refine, vertex_region
from codec import relocate as relocate_module
from codec.relocate import relocate
from test_delaunay import canonical

DATA = Path(__file__).parent / "data"


def moon(h=64, w=64):
    return np.asarray(Image.open(DATA / "moon-64.png"))[:h, :w].astype(np.float64)[:, :, None]


def astronaut(h=32, w=32):
    return np.asarray(Image.open(DATA / "astronaut-rgb-64.png"))[:h, :w].astype(np.float64)


def dem_signed():
    """The DEM crop shifted to negative and positive floats."""
    dem = np.load(DATA / "jacksboro-dem-48.npy").astype(np.float64)
    return (dem - dem.mean())[:, :, None] / 7.0


def noise(h, w, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (h, w, 1)).astype(np.float64)


def refined(image, n, grid=1):
    return refine.refine(image, "SVS", points=n, grid=grid).points


def fit_sse(points, image):
    """Squared error of the least-squares planes of the Delaunay mesh of ``points``."""
    h, w = image.shape[:2]
    _, triangles = delaunay.triangulate(points[4:], w, h)
    values = fit.least_squares_fit(points, triangles, image, image[points[:, 1], points[:, 0]])
    return naive.plane_sse(points, triangles, values, image)


def check_valid(new, old, image, grid, reach):
    """The contract of `relocate`; ``reach``: the largest move in pixels per axis."""
    h, w = image.shape[:2]
    assert new.dtype == np.int64 and new.shape == old.shape
    np.testing.assert_array_equal(new[:4], old[:4])
    assert len({tuple(p) for p in new.tolist()}) == len(new)
    assert (new >= 0).all() and (new[:, 0] < w).all() and (new[:, 1] < h).all()
    moved = (new != old).any(axis=1)
    assert (new[moved] % grid == 0).all()
    assert (np.abs(new - old) <= reach).all()
    delaunay.triangulate(new[4:], w, h)  # a valid mesh


CASES = {
    "2x2 corners": (noise(2, 2), 4, 1),
    "2x17": (noise(2, 17), 9, 1),
    "17x2 grid 2": (noise(17, 2), 7, 2),
    "corners only": (moon(16, 16), 4, 1),
    "odd size grid 2": (moon(33, 31), 40, 2),
    "rgb": (astronaut(), 60, 1),
    "signed float": (dem_signed(), 70, 1),
    "noise grid 3": (noise(31, 29, seed=2), 50, 3),
}


@pytest.mark.parametrize("name", CASES)
def test_returns_valid_points_that_do_not_raise_the_error(name):
    image, n, grid = CASES[name]
    points = refined(image, n, grid)
    new = relocate(image, points, grid=grid, passes=2, radius=2)
    check_valid(new, points, image, grid, 2 * 2 * grid)
    assert fit_sse(new, image) <= fit_sse(points, image) * (1 + 1e-9) + 1e-9


@pytest.mark.parametrize("grid", [1, 2])
def test_each_pass_lowers_the_error_of_a_natural_crop(grid):
    image = moon()
    points = refined(image, 80, grid)
    errors = [fit_sse(relocate(image, points, grid=grid, passes=p, radius=2), image)
              for p in range(3)]
    assert errors[1] < 0.97 * errors[0]
    assert errors[2] <= errors[1] * (1 + 1e-9)


def test_points_off_the_grid_move_onto_it():
    image = moon(48, 48)
    points = refined(image, 60, grid=1)
    assert (points[4:] % 2 != 0).any()
    new = relocate(image, points, grid=2, passes=2, radius=1)
    assert (new != points).any()
    check_valid(new, points, image, 2, 2 * 2)


def test_constant_image_moves_nothing():
    image = np.full((32, 32, 1), 17.0)
    points = refined(noise(32, 32), 30)
    np.testing.assert_array_equal(relocate(image, points, passes=3, radius=2), points)


def test_deterministic_and_input_untouched():
    image = moon()
    points = refined(image, 80)
    copy = points.copy()
    first = relocate(image, points, passes=3, radius=2)
    np.testing.assert_array_equal(points, copy)
    np.testing.assert_array_equal(relocate(image, points, passes=3, radius=2), first)


def test_strips_in_parallel_give_the_same_points_for_any_thread_count():
    image = np.tile(moon(), (2, 4, 1))  # 128 x 256: wide enough for parallel strips
    points = refined(image, 6000)
    h, w = image.shape[:2]
    assert relocate_module._strips(w, h, len(points)) >= 3
    before = numba.get_num_threads()
    try:
        runs = []
        for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
            numba.set_num_threads(threads)
            runs.append(relocate(image, points, passes=2, radius=2))
    finally:
        numba.set_num_threads(before)
    assert (runs[0] != points).any()
    check_valid(runs[0], points, image, 1, 2 * 2)
    for run in runs[1:]:
        np.testing.assert_array_equal(run, runs[0])


def test_two_dimensional_image_is_one_channel():
    image = moon(40, 40)
    points = refined(image, 40)
    np.testing.assert_array_equal(relocate(image[:, :, 0], points, radius=2),
                                  relocate(image, points, radius=2))


@pytest.mark.parametrize("passes, radius", [(0, 2), (3, 0)])
def test_no_pass_or_no_radius_returns_the_points(passes, radius):
    image = moon()
    points = refined(image, 80)
    np.testing.assert_array_equal(relocate(image, points, passes=passes, radius=radius),
                                  points)


@pytest.mark.parametrize("shape", [(1, 40), (40, 1)])
def test_line_image_returns_the_points(shape):
    image = noise(*shape)
    points = refined(image, 8)
    np.testing.assert_array_equal(relocate(image, points, passes=3, radius=2), points)


BAD = {
    "corners out of order": lambda p: p[[1, 0, 2, 3] + list(range(4, len(p)))],
    "no corners": lambda p: p[4:],
    "outside": lambda p: np.vstack([p, [[40, 3]]]),
    "negative": lambda p: np.vstack([p, [[-1, 3]]]),
    "duplicate": lambda p: np.vstack([p, p[5:6]]),
    "floats": lambda p: p.astype(np.float64),
    "wrong shape": lambda p: p[:, :1],
}


@pytest.mark.parametrize("name", BAD)
def test_bad_points_raise_value_error(name):
    image = moon(32, 32)
    points = BAD[name](refined(image, 20))
    with pytest.raises(ValueError):
        relocate(image, points)


@pytest.mark.parametrize("kwargs", [dict(grid=0), dict(grid=1.5), dict(passes=-1),
                                    dict(radius=-1), dict(radius="2")])
def test_bad_arguments_raise_value_error(kwargs):
    image = moon(32, 32)
    with pytest.raises(ValueError):
        relocate(image, refined(image, 20), **kwargs)


def test_bad_image_raises_value_error():
    with pytest.raises(ValueError):
        relocate(np.zeros((4, 4, 1, 1)), np.array([(0, 0), (3, 0), (0, 3), (3, 3)]))


@pytest.mark.parametrize("name", ["odd size grid 2", "rgb", "signed float"])
def test_compass_search_gives_valid_points_that_do_not_raise_the_error(name):
    image, n, grid = CASES[name]
    points = refined(image, n, grid)
    new = relocate(image, points, grid=grid, passes=2, radius=2, compass=True)
    check_valid(new, points, image, grid, 2 * 2 * grid)
    assert fit_sse(new, image) <= fit_sse(points, image) * (1 + 1e-9) + 1e-9


def test_compass_search_within_one_step_is_the_full_search():
    image = moon()
    points = refined(image, 80)
    np.testing.assert_array_equal(relocate(image, points, passes=2, radius=1, compass=True),
                                  relocate(image, points, passes=2, radius=1))


def test_later_passes_revisit_the_rings_around_moved_vertices():
    points = refined(moon(), 60)
    mesh = delaunay.empty_mesh(len(points))
    delaunay.init_rectangle(mesh, 64, 64)
    mesh.px[:], mesh.py[:] = points[:, 0], points[:, 1]
    assert delaunay.insert_all(mesh, np.arange(4, len(points)), delaunay.flip_stack(mesh)) \
        == delaunay.OK
    triangles = mesh.tri[:3 * mesh.count[1]].reshape(-1, 3)
    changed = np.zeros(len(points), bool)
    changed[30] = True
    one = {int(u) for t in triangles if 30 in t for u in t}
    two = {int(u) for t in triangles if one & set(t.tolist()) for u in t}
    assert set(np.flatnonzero(relocate_module._near(mesh, changed, 1))) == one
    assert set(np.flatnonzero(relocate_module._near(mesh, changed, 2))) == two


def test_a_sweep_keeps_its_mesh_the_delaunay_triangulation_of_the_moved_points():
    image = moon(48, 48)
    points = refined(image, 70)
    n = len(points)
    img = np.ascontiguousarray(image, np.float32)  # as relocate reads it
    px, py = points[:, 0].copy(), points[:, 1].copy()
    owner = np.full((48, 48), -1, np.int64)
    owner[py, px] = np.arange(n)
    state = relocate_module.Points(px, py, img[py, px].astype(np.float64), owner)
    state.values[:] = fit.delaunay_fit(points, img, state.values)[1]
    shared = relocate_module.Shared(state, img,
                                    relocate_module.Candidates(1, relocate_module._offsets(2),
                                                               False),
                                    vertex_region.new_sweep_mesh(n))
    with ThreadPoolExecutor(1) as pool:
        moved = relocate_module._sweep(shared, [relocate_module._new_worker(1)],
                                       np.arange(4, n), np.zeros(n, np.int64), pool,
                                       np.ones(n, np.bool_))
    assert moved > 0 and (np.stack([px, py], 1) != points).any()
    mesh, now = shared.sweep.mesh, np.stack([px, py], 1)
    triangles = mesh.tri[:3 * mesh.count[1]].reshape(-1, 3)
    _, expected = delaunay.triangulate(now[4:], 48, 48)
    assert canonical(now, triangles) == canonical(now, expected)
    for u in range(n):  # each vertex's triangle, which its star starts from, holds it
        assert u in triangles[shared.sweep.vertex_triangle[u]]
