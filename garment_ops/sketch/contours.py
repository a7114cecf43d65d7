"""Line segments on a mesh: occluding contours, suggestive contours, boundaries.

A zero set of a per-vertex scalar ``f`` is extracted per face by linear
interpolation along the edges whose end values differ in sign: each such face
gives one segment between two edge points. Segments are identified by the
global edge id of their end points, so :func:`chain` can join them into
polylines.

Suggestive contours follow DeCarlo et al. 2003 for a view vector ``v`` (from the
surface to the eye): zero crossings of the radial curvature ``kr`` where its
derivative along the projected view direction ``w`` is positive and the surface
is not seen head-on. Cloth is two-sided: at each vertex the normal is flipped
to face the eye, which negates ``kr`` (a ridge seen from inside is a valley).
Thresholds are scale-free: ``D_w kr * L**2`` with L the projected extent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .curvature import Curvature

__all__ = ["Segments", "MeshEdges", "mesh_edges", "zero_set", "suggestive_mask", "boundary_segments", "chain"]


@dataclass(frozen=True)
class MeshEdges:
    """Unique undirected edges of a mesh.

    edges: (e, 2) int64 vertex pairs (sorted); face_edge: (m, 3) the id of face
    edge c, which runs from corner c to corner c+1; count: (e,) faces per edge;
    edge_face: (e,) one incident face per edge.
    """

    edges: np.ndarray
    face_edge: np.ndarray
    count: np.ndarray
    edge_face: np.ndarray


@dataclass(frozen=True)
class Segments:
    """Line segments lying on mesh faces.

    p0, p1: (s, 3) float64 end points (mesh units); face: (s,) the face each
    segment lies on; n0, n1: (s,) int64 node ids of the end points (equal ids
    are the same point, used for chaining).
    """

    p0: np.ndarray
    p1: np.ndarray
    face: np.ndarray
    n0: np.ndarray
    n1: np.ndarray

    def __len__(self) -> int:
        return len(self.face)


def mesh_edges(faces: np.ndarray, n_verts: int) -> MeshEdges:
    """Unique edges of ``faces`` (m, 3); face edge c runs from corner c to c+1."""
    a = faces
    b = np.roll(faces, -1, axis=1)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = (lo * np.int64(n_verts) + hi).reshape(-1)
    uniq, inv, count = np.unique(key, return_inverse=True, return_counts=True)
    edges = np.stack([uniq // n_verts, uniq % n_verts], axis=1)
    face_edge = inv.reshape(-1, 3)
    edge_face = np.empty(len(uniq), dtype=np.int64)
    edge_face[inv] = np.repeat(np.arange(len(faces)), 3)
    return MeshEdges(edges=edges, face_edge=face_edge, count=count, edge_face=edge_face)


def non_manifold_edges(faces: np.ndarray, n_verts: int) -> int:
    """How many edges of ``faces`` (m, 3) are shared by three or more faces (a
    contour along such an edge is ill-defined: which two faces does it separate?)."""
    return int((mesh_edges(np.asarray(faces, np.int64), n_verts).count > 2).sum())


def zero_set(verts: np.ndarray, faces: np.ndarray, medges: MeshEdges, f: np.ndarray, mask: np.ndarray | None = None) -> Segments:
    """Segments of the zero set of the per-vertex scalar ``f`` (n,).

    mask: optional (m,) bool, faces allowed to contribute.
    """
    fv = f[faces]  # (m, 3)
    pos = fv > 0
    fv = np.where(fv == 0, 1e-30, fv)
    cross = pos != np.roll(pos, -1, axis=1)  # face edge c: corner c -> c+1
    sel = np.any(cross, axis=1)
    if mask is not None:
        sel &= mask
    idx = np.flatnonzero(sel)
    if len(idx) == 0:
        e = np.zeros((0, 3))
        z = np.zeros(0, dtype=np.int64)
        return Segments(e, e, z, z, z)
    cr = cross[idx]
    # The two crossing edges of each selected face (exactly two for a linear field).
    order = np.argsort(~cr, axis=1, kind="stable")[:, :2]
    rows = np.arange(len(idx))[:, None]
    fa = faces[idx]
    va = fa[rows, order]
    vb = fa[rows, (order + 1) % 3]
    ga = fv[idx][rows, order]
    gb = fv[idx][rows, (order + 1) % 3]
    t = ga / (ga - gb)
    pts = verts[va] + t[..., None] * (verts[vb] - verts[va])
    nodes = medges.face_edge[idx][rows, order]
    return Segments(p0=pts[:, 0], p1=pts[:, 1], face=idx, n0=nodes[:, 0], n1=nodes[:, 1])


def face_gradient(verts: np.ndarray, faces: np.ndarray, fn: np.ndarray, area: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Gradient (m, 3) of the linear interpolant of per-vertex ``f`` on each face."""
    p = verts[faces]
    e0 = p[:, 2] - p[:, 1]
    e1 = p[:, 0] - p[:, 2]
    e2 = p[:, 1] - p[:, 0]
    fv = f[faces]
    g = fv[:, 0, None] * np.cross(fn, e0) + fv[:, 1, None] * np.cross(fn, e1) + fv[:, 2, None] * np.cross(fn, e2)
    return g / np.maximum(2.0 * area, 1e-300)[:, None]


def suggestive_mask(
    verts: np.ndarray,
    faces: np.ndarray,
    fn: np.ndarray,
    area: np.ndarray,
    curv: Curvature,
    view: np.ndarray,
    extent: float,
    threshold: float,
    min_angle_deg: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The two-sided radial curvature (n,) and the faces (m,) allowed to carry it.

    A face qualifies when its three vertices face the eye from the same side,
    ``D_w kr * extent**2 > threshold`` on it, and its mean |n.v| is below
    ``cos(min_angle_deg)``.
    """
    ndv = curv.normals @ view
    side = np.where(ndv >= 0, 1.0, -1.0)
    kr = curv.radial(view) * side
    sf = side[faces]
    same_side = (sf[:, 0] == sf[:, 1]) & (sf[:, 1] == sf[:, 2])
    w = view[None, :] - (fn @ view)[:, None] * fn
    wn = np.linalg.norm(w, axis=1)
    w = w / np.maximum(wn, 1e-12)[:, None]
    grad = face_gradient(verts, faces, fn, area, kr)
    dwkr = np.einsum("ij,ij->i", grad, w) * extent**2
    not_head_on = np.abs(ndv[faces]).mean(axis=1) < np.cos(np.deg2rad(min_angle_deg))
    return kr, same_side & not_head_on & (dwkr > threshold) & (wn > 1e-6)


def boundary_segments(verts: np.ndarray, medges: MeshEdges) -> Segments:
    """Boundary edges (one incident face) as segments; node ids are vertex ids."""
    b = np.flatnonzero(medges.count == 1)
    e = medges.edges[b]
    return Segments(p0=verts[e[:, 0]], p1=verts[e[:, 1]], face=medges.edge_face[b], n0=e[:, 0], n1=e[:, 1])


def chain(n0: np.ndarray, n1: np.ndarray) -> list[tuple[list[int], list[bool]]]:
    """Join segments with shared node ids into polylines.

    Returns a list of (segment ids, forward flags) in walking order; a polyline
    stops at nodes whose degree is not 2 (junctions and ends), loops are closed.
    """
    n = len(n0)
    if n == 0:
        return []
    ends = np.concatenate([n0, n1])
    _, inv = np.unique(ends, return_inverse=True)
    ia, ib = inv[:n], inv[n:]
    deg = np.bincount(inv)
    order = np.argsort(inv, kind="stable")
    start = np.concatenate([[0], np.cumsum(deg)])
    inc = (order % n).tolist()
    start_l = start.tolist()
    deg_l = deg.tolist()
    ia_l, ib_l = ia.tolist(), ib.tolist()
    used = [False] * n
    out: list[tuple[list[int], list[bool]]] = []

    def walk(node: int, seg: int) -> None:
        segs: list[int] = []
        fwd: list[bool] = []
        while True:
            used[seg] = True
            forward = ia_l[seg] == node
            segs.append(seg)
            fwd.append(forward)
            node = ib_l[seg] if forward else ia_l[seg]
            if deg_l[node] != 2:
                break
            s0 = inc[start_l[node]]
            s1 = inc[start_l[node] + 1]
            nxt = s1 if s0 == seg else s0
            if used[nxt]:
                break
            seg = nxt
        out.append((segs, fwd))

    for node in np.flatnonzero(deg != 2).tolist():
        for k in range(start_l[node], start_l[node + 1]):
            s = inc[k]
            if not used[s]:
                walk(node, s)
    for s in range(n):
        if not used[s]:
            walk(ia_l[s], s)
    return out
