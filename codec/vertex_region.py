"""The region around a vertex that relocation visits, in the sweep's mesh.

For a visited vertex ``v``: its rings (`rings`), its 1-ring ``N1`` and the triangles ``R``
touching ``v`` or ``N1`` (`free_region`), the Delaunay triangulation of the corners and
the 3-ring of ``v`` without ``v`` (`base_mesh`), the triangles over ``R`` once ``v`` is at a
candidate pixel (`local_triangles`), and those put in ``R``'s place in the mesh
(`replace_region`). Layout as in `codec.delaunay`: triangle ``t`` owns the half-edges
``3t, 3t+1, 3t+2``.

The sweep's mesh and its visit marks (`SweepMesh`) are shared by the threads of a sweep;
`Region` and `LocalMeshes` are one thread's scratch.
"""
from collections import namedtuple

import numpy as np

from . import delaunay
from ._jit import jit, jit_inline, jit_noalloc
from .delaunay import init_rectangle, insert, insert_all, locate, orient2d

MAX_FREE = 96     # largest N1 + 1 handled (else the vertex is skipped)
MAX_LOCAL = 1024  # largest 3-ring handled
MAX_REGION = 512  # largest triangle count of R

SweepMesh = namedtuple("SweepMesh", "mesh vertex_triangle vertex_visit ring_level "
                                    "triangle_visit free_index")
"""The sweep's triangulation ``mesh``, kept current as vertices move, a triangle of each
vertex ``vertex_triangle``, and the marks of a visit (its number: the visited vertex + 1):
``vertex_visit[u]`` is the visit whose rings hold ``u``, at BFS depth ``ring_level[u]``,
``triangle_visit[t]`` the visit whose R holds mesh triangle ``t``, ``free_index[u]`` the
unknown of a free vertex ``u`` in the region's least squares, else -1."""

Region = namedtuple("Region", "star ring triangles mesh_triangles candidate best best_values "
                              "boundary twins")
"""One thread's visit: the triangles around a vertex ``star``, the visited vertex's rings
``ring`` (BFS order), R's ``triangles`` (vertex triples) at the mesh triangles
``mesh_triangles``, a candidate's triangles over R ``candidate``, and the best
candidate's ``best`` and refit free values ``best_values``. `replace_region` lists R's
boundary half-edges ``(a, b, twin)`` in ``boundary`` and the new half-edges' ``twins``."""

LocalMeshes = namedtuple("LocalMeshes", "base local to_global stack dirty is_dirty")
"""One thread's local triangulations: ``base`` of the corners and the 3-ring without the
visited vertex, ``local``: ``base`` with a candidate; ``to_global``: local to global vertex
index; ``stack``: their flip stack; ``dirty``, ``is_dirty``: empty (`delaunay.insert`
keeps no dirty list here)."""


def new_sweep_mesh(n):
    """A `SweepMesh` for ``n`` points, not triangulated yet."""
    return SweepMesh(mesh=delaunay.empty_mesh(n), vertex_triangle=np.zeros(n, np.int64),
                     vertex_visit=np.zeros(n, np.int64), ring_level=np.zeros(n, np.int64),
                     triangle_visit=np.zeros(2 * n, np.int64),
                     free_index=np.full(n, -1, np.int64))


def new_region(channels):
    """An empty `Region` for a visit of an image of ``channels`` channels."""
    def triples():
        return np.empty((MAX_REGION, 3), np.int64)

    return Region(star=np.empty(MAX_REGION, np.int64), ring=np.empty(MAX_LOCAL, np.int64),
                  triangles=triples(), mesh_triangles=np.empty(MAX_REGION, np.int64),
                  candidate=triples(), best=triples(),
                  best_values=np.empty((MAX_FREE, channels)),
                  boundary=np.empty((3 * MAX_REGION, 3), np.int64),
                  twins=np.empty(3 * MAX_REGION, np.int64))


def new_local_meshes():
    """Empty `LocalMeshes` for a 3-ring of up to `MAX_LOCAL` vertices."""
    base = delaunay.empty_mesh(MAX_LOCAL + 8)
    return LocalMeshes(base=base, local=delaunay.empty_mesh(MAX_LOCAL + 8),
                       to_global=np.empty(MAX_LOCAL + 8, np.int64),
                       stack=np.empty(len(delaunay.flip_stack(base)), np.int64),
                       dirty=np.empty(0, np.int64), is_dirty=np.empty(0, np.bool_))


@jit_noalloc
def _star(mesh, vertex_triangle, u, out):
    """The triangles around vertex ``u`` into ``out``, by turning around it through the
    twin half-edges from its triangle ``vertex_triangle[u]`` (both ways on the hull);
    their count, or -1 if ``out`` overflows."""
    tri, half = mesh.tri, mesh.half
    t0 = vertex_triangle[u]
    e0 = np.int64(3 * t0)
    while tri[e0] != u:
        e0 += 1
    count = 0
    # counterclockwise: across the half-edge that ends at u; then, if that reached the
    # hull, clockwise from the start: across the one leaving u
    for step in (2, 1):
        f = e0 if step == 2 else np.int64(half[e0])
        while f >= 0:
            t = f // 3
            if step == 2 and count > 0 and t == t0:
                return count
            if count >= out.shape[0]:
                return -1
            out[count] = t
            count += 1
            f = half[3 * t + (f + step) % 3]
    return count


@jit_noalloc
def rings(sweep, region, v, visit, depth, strip, in_strip):
    """Vertices within ``depth`` edges of ``v`` (BFS) into ``region.ring``, their levels in
    ``sweep.ring_level``; ``sweep.vertex_visit[u] == visit`` marks them. Returns their
    count, or -1 if there are too many or, with ``in_strip``, one is in another ``strip``
    than v (that one unmarked: another thread may be marking it)."""
    out, stamp, level, tri = region.ring, sweep.vertex_visit, sweep.ring_level, sweep.mesh.tri
    out[0] = v
    stamp[v] = visit
    level[v] = 0
    count, head = 1, 0
    while head < count:
        u = out[head]
        head += 1
        if level[u] >= depth:
            continue
        ntri = _star(sweep.mesh, sweep.vertex_triangle, u, region.star)
        if ntri < 0:
            return -1
        for k in range(ntri):
            t = region.star[k]
            for i in range(3):
                w = tri[3 * t + i]
                if in_strip and strip[w] != strip[v]:
                    return -1
                if stamp[w] != visit:
                    if count >= out.shape[0]:
                        return -1
                    stamp[w] = visit
                    level[w] = level[u] + 1
                    out[count] = w
                    count += 1
    return count


@jit_noalloc
def release(ring, count, free_index):
    """Mark the vertices ``ring[:count]`` fixed again."""
    for k in range(count):
        free_index[ring[k]] = -1


@jit_noalloc
def free_region(points, sweep, region, count, visit):
    """Number the free vertices (the visited vertex and its 1-ring, the first entries of
    ``region.ring[:count]``: BFS levels ascend) in ``sweep.free_index`` and list their
    triangles, the region R, in ``region.triangles``. Returns (free count, triangle
    count, twice R's area), the counts -1 if a limit is exceeded."""
    px, py, ring, level = points.px, points.py, region.ring, sweep.ring_level
    tri, triangle_visit, free_index = sweep.mesh.tri, sweep.triangle_visit, sweep.free_index
    nfree = 0
    for k in range(count):
        if level[ring[k]] > 1:
            break
        if nfree >= MAX_FREE:
            return -1, -1, 0
        free_index[ring[k]] = nfree
        nfree += 1
    nreg = 0
    area = 0
    for k in range(nfree):
        u = ring[k]
        ntri = _star(sweep.mesh, sweep.vertex_triangle, u, region.star)
        if ntri < 0:
            return -1, -1, 0
        for q in range(ntri):
            t = region.star[q]
            if triangle_visit[t] == visit:
                continue
            if nreg >= MAX_REGION:
                return -1, -1, 0
            triangle_visit[t] = visit
            region.mesh_triangles[nreg] = t
            a, b, c = tri[3 * t], tri[3 * t + 1], tri[3 * t + 2]
            region.triangles[nreg, 0], region.triangles[nreg, 1] = a, b
            region.triangles[nreg, 2] = c
            area += orient2d(px[a], py[a], px[b], py[b], px[c], py[c])
            nreg += 1
    return nfree, nreg, area


@jit
def base_mesh(points, ring, count, v, meshes):
    """Triangulate the corners and the 3-ring ``ring[:count]`` of ``v`` without ``v`` into
    ``meshes.base`` (``meshes.to_global``: local to global index); False if that fails."""
    base, to_global = meshes.base, meshes.to_global
    init_rectangle(base, points.owner.shape[1], points.owner.shape[0])
    for k in range(4):
        to_global[k] = k
    nl = 4
    for k in range(count):
        u = ring[k]
        if u < 4 or u == v:
            continue
        to_global[nl] = u
        base.px[nl], base.py[nl] = points.px[u], points.py[u]
        nl += 1
    return insert_all(base, np.arange(4, nl), meshes.stack) == delaunay.OK


@jit_inline
def _in_ring(sweep, u, depth, visit):
    """Is vertex ``u`` within ``depth`` rings of the visited vertex?"""
    return sweep.vertex_visit[u] == visit and sweep.ring_level[u] <= depth


@jit_noalloc
def local_triangles(points, sweep, region, meshes, v, cx, cy, visit, area):
    """The triangles over R once ``v`` moves to ``(cx, cy)``, into ``region.candidate``.

    They are the triangles of the base mesh with the candidate added that touch the
    1-ring or the candidate; all their vertices must lie in the 2-ring and they must
    cover R's (twice) ``area`` exactly. Returns their count, or -1. Leaves ``v`` at the
    candidate in ``points.px, py`` when it succeeds."""
    base, local, to_global = meshes.base, meshes.local, meshes.to_global
    nb, mb = base.count[0], base.count[1]
    for k in range(nb):  # element loops: a slice copy may allocate (jit_noalloc)
        local.px[k], local.py[k] = base.px[k], base.py[k]
    for e in range(3 * mb):
        local.tri[e], local.half[e] = base.tri[e], base.half[e]
    local.count[0], local.count[1] = nb, mb
    to_global[nb] = v
    local.px[nb], local.py[nb] = cx, cy
    t = locate(local, cx, cy, 0)
    if t < 0 or insert(local, nb, t, meshes.stack, meshes.dirty, meshes.is_dirty,
                       np.int64(0)) < 0:
        return -1
    local.count[0] += 1
    candidate = region.candidate
    ncand = 0
    for lt in range(local.count[1]):
        a = to_global[local.tri[3 * lt]]
        b = to_global[local.tri[3 * lt + 1]]
        c = to_global[local.tri[3 * lt + 2]]
        if not (_in_ring(sweep, a, np.int64(1), visit) or _in_ring(sweep, b, np.int64(1), visit)
                or _in_ring(sweep, c, np.int64(1), visit)):
            continue
        if (not (_in_ring(sweep, a, np.int64(2), visit) and _in_ring(sweep, b, np.int64(2), visit)
                 and _in_ring(sweep, c, np.int64(2), visit)) or ncand >= MAX_REGION):
            return -1
        candidate[ncand, 0], candidate[ncand, 1], candidate[ncand, 2] = a, b, c
        ncand += 1
    px, py = points.px, points.py
    ox, oy = px[v], py[v]
    px[v], py[v] = cx, cy
    covered = 0
    for k in range(ncand):
        a, b, c = candidate[k, 0], candidate[k, 1], candidate[k, 2]
        covered += orient2d(px[a], py[a], px[b], py[b], px[c], py[c])
    if covered != area:
        px[v], py[v] = ox, oy
        return -1
    return ncand


@jit_noalloc
def replace_region(sweep, region, nreg, visit):
    """Put the triangles ``region.best[:nreg]`` in the place of R's (``region.mesh_triangles``)
    in the mesh, linked to each other and to the triangles around R; False (and the mesh
    unchanged) unless each of their edges has a twin among them or is one of R's
    boundary edges."""
    tri, half, boundary = sweep.mesh.tri, sweep.mesh.half, region.boundary
    slots = region.mesh_triangles
    nb = 0
    for k in range(nreg):  # R's boundary: half-edges a -> b whose twin is outside R
        t = slots[k]
        for i in range(3):
            e = 3 * t + i
            f = half[e]
            if f < 0 or sweep.triangle_visit[f // 3] != visit:
                boundary[nb, 0], boundary[nb, 1] = tri[e], tri[3 * t + (i + 1) % 3]
                boundary[nb, 2] = f
                nb += 1
    new, twins = region.best, region.twins
    for k in range(nreg):  # every new half-edge's twin: new, or R's boundary's
        for i in range(3):
            a, b = new[k, i], new[k, (i + 1) % 3]
            f = -2
            for q in range(nreg):
                for j in range(3):
                    if new[q, j] == b and new[q, (j + 1) % 3] == a:
                        f = 3 * slots[q] + j
            for q in range(nb):
                if f == -2 and boundary[q, 0] == a and boundary[q, 1] == b:
                    f = boundary[q, 2]
            if f == -2:
                return False
            twins[3 * k + i] = f
    for k in range(nreg):
        t = slots[k]
        for i in range(3):
            tri[3 * t + i] = new[k, i]
            sweep.vertex_triangle[new[k, i]] = t
    for k in range(nreg):
        for i in range(3):
            e, f = 3 * slots[k] + i, twins[3 * k + i]
            half[e] = f
            if f >= 0:
                half[f] = e
    return True
