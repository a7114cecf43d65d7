"""Mesh geometry for bodies: plane sections, tape-measure girths, closest points.

Pure numpy/scipy functions on plain arrays; every length is in the unit of the
vertices (metres for bodies).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, cKDTree


def mesh_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique edges of a triangle mesh and the edges of each face.

    faces: (m, 3) int. Returns edges (e, 2) int64 (sorted pairs) and
    face_edges (m, 3) int64 (edge ids of the sides v0v1, v1v2, v2v0).
    """
    f = np.asarray(faces, dtype=np.int64)
    sides = np.stack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=1).reshape(-1, 2)
    sides.sort(axis=1)
    edges, inverse = np.unique(sides, axis=0, return_inverse=True)
    return edges, inverse.reshape(-1, 3)


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal in-plane axes for a unit normal."""
    a = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(normal, a)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(normal, u)])


def edge_plane_points(verts: np.ndarray, edges: np.ndarray, origin, normal) -> np.ndarray:
    """Points where the given edges cross a plane (no connectivity).

    verts: (n, 3); edges: (e, 2); origin, normal: (3,). Returns (k, 3) float64.
    A vertex exactly on the plane counts as below it, so every crossing is found once.
    """
    n = np.asarray(normal, dtype=np.float64)
    d = (np.asarray(verts, dtype=np.float64) - np.asarray(origin, dtype=np.float64)) @ n
    de = d[edges]
    cross = (de[:, 0] > 0) != (de[:, 1] > 0)
    e = edges[cross]
    d0, d1 = de[cross, 0], de[cross, 1]
    t = (d0 / (d0 - d1))[:, None]
    v0 = verts[e[:, 0]].astype(np.float64)
    return v0 + t * (verts[e[:, 1]] - v0)


def plane_sections(
    verts: np.ndarray,
    edges: np.ndarray,
    face_edges: np.ndarray,
    origin,
    normal,
) -> list[np.ndarray]:
    """Connected pieces of the section of (a subset of) a mesh by a plane.

    verts: (n, 3); edges: (e, 2) from :func:`mesh_edges`; face_edges: (m', 3), the
    rows of the faces to cut (a subset selects a region). Returns a list of (k, 3)
    float64 point arrays, one per connected loop or open curve.
    """
    n = np.asarray(normal, dtype=np.float64)
    d = (np.asarray(verts, dtype=np.float64) - np.asarray(origin, dtype=np.float64)) @ n
    de = d[edges]
    cross = (de[:, 0] > 0) != (de[:, 1] > 0)
    fc = cross[face_edges]
    keep = fc.sum(axis=1) == 2
    if not keep.any():
        return []
    pairs = face_edges[keep][fc[keep]].reshape(-1, 2)
    nodes, inv = np.unique(pairs, return_inverse=True)
    inv = inv.reshape(-1, 2)
    k = len(nodes)
    graph = coo_matrix((np.ones(len(inv)), (inv[:, 0], inv[:, 1])), shape=(k, k))
    ncomp, labels = connected_components(graph, directed=False)
    e = edges[nodes]
    d0, d1 = de[nodes, 0], de[nodes, 1]
    t = (d0 / (d0 - d1))[:, None]
    v0 = verts[e[:, 0]].astype(np.float64)
    pts = v0 + t * (verts[e[:, 1]] - v0)
    return [pts[labels == c] for c in range(ncomp)]


def hull_perimeter(points: np.ndarray, normal) -> float:
    """Perimeter of the convex hull of points projected on the plane of ``normal``.

    points: (k, 3). Returns 0.0 for fewer than 3 points or a degenerate set.
    """
    if len(points) < 3:
        return 0.0
    uv = np.asarray(points, dtype=np.float64) @ _plane_basis(np.asarray(normal, dtype=np.float64)).T
    try:
        return float(ConvexHull(uv).area)  # in 2D, "area" is the perimeter
    except Exception:  # qhull raises on collinear/degenerate input
        return 0.0


def hull_contains(points: np.ndarray, normal, query) -> bool:
    """Whether ``query`` (3,) projects inside the 2D convex hull of ``points`` (k, 3)."""
    if len(points) < 3:
        return False
    basis = _plane_basis(np.asarray(normal, dtype=np.float64))
    uv = np.asarray(points, dtype=np.float64) @ basis.T
    q = np.asarray(query, dtype=np.float64) @ basis.T
    try:
        hull = ConvexHull(uv)
    except Exception:
        return False
    return bool((hull.equations[:, :2] @ q + hull.equations[:, 2] <= 1e-9).all())


def loop_girth(
    verts: np.ndarray,
    edges: np.ndarray,
    face_edges: np.ndarray,
    origin,
    normal,
) -> float:
    """Tape-measure girth of the limb around ``origin`` in the plane (origin, normal).

    The section piece whose convex hull contains ``origin`` (the smallest such one)
    is measured; a tape measure spans concavities, hence the hull perimeter.
    Returns 0.0 when no piece surrounds the origin.
    """
    best = 0.0
    for piece in plane_sections(verts, edges, face_edges, origin, normal):
        if hull_contains(piece, normal, origin):
            g = hull_perimeter(piece, normal)
            if best == 0.0 or g < best:
                best = g
    return best


def closest_points_on_mesh(
    points: np.ndarray, verts: np.ndarray, faces: np.ndarray, k: int = 16
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points on a fine triangle mesh.

    Searches the ``k`` faces with the nearest centroids of each point (exact for
    meshes whose triangles are small next to the query distance).
    points: (p, 3); verts: (n, 3); faces: (m, 3).
    Returns closest (p, 3) float64, face ids (p,) int64, distances (p,) float64.
    """
    pts = np.asarray(points, dtype=np.float64)
    tri = np.asarray(verts, dtype=np.float64)[faces]  # (m, 3, 3)
    tree = cKDTree(tri.mean(axis=1))
    k = min(k, len(faces))
    _, cand = tree.query(pts, k=k)
    cand = cand.reshape(len(pts), k)
    a, b, c = tri[cand, 0], tri[cand, 1], tri[cand, 2]  # (p, k, 3)
    q = closest_point_on_triangles(pts[:, None, :], a, b, c)
    dist = np.linalg.norm(q - pts[:, None, :], axis=2)
    j = np.argmin(dist, axis=1)
    rows = np.arange(len(pts))
    return q[rows, j], cand[rows, j], dist[rows, j]


def closest_point_on_triangles(p, a, b, c):
    """Closest points on triangles (a, b, c) to p; broadcasting (..., 3) arrays.

    Ericson, Real-Time Collision Detection, 5.1.5, vectorised.
    """
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("...i,...i", ab, ap)
    d2 = np.einsum("...i,...i", ac, ap)
    bp = p - b
    d3 = np.einsum("...i,...i", ab, bp)
    d4 = np.einsum("...i,...i", ac, bp)
    cp = p - c
    d5 = np.einsum("...i,...i", ab, cp)
    d6 = np.einsum("...i,...i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v = vb / denom
        w = vc / denom
    res = a + ab * v[..., None] + ac * w[..., None]  # interior
    # Edge regions (later assignments take priority in the order below).
    with np.errstate(divide="ignore", invalid="ignore"):
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
    m = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
    res = np.where(m[..., None], b + (c - b) * t_bc[..., None], res)
    m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    res = np.where(m[..., None], a + ac * t_ac[..., None], res)
    m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    res = np.where(m[..., None], a + ab * t_ab[..., None], res)
    # Vertex regions.
    res = np.where(((d6 >= 0) & (d5 <= d6))[..., None], c, res)
    res = np.where(((d3 >= 0) & (d4 <= d3))[..., None], b, res)
    res = np.where(((d1 <= 0) & (d2 <= 0))[..., None], a, res)
    return res


def barycentric(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (p, 3) of points p (p, 3) in triangles tri (p, 3, 3)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1, v2 = b - a, c - a, p - a
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.stack([1.0 - v - w, v, w], axis=1)


def winding_numbers(points: np.ndarray, verts: np.ndarray, faces: np.ndarray, chunk: int = 256) -> np.ndarray:
    """Generalised winding numbers of points w.r.t. a closed, outward-oriented mesh.

    About 1 inside, 0 outside, 0.5 on the surface. points: (p, 3). Returns (p,).
    Cost O(p * m): meant for checks on a few hundred points.
    """
    tri = np.asarray(verts, dtype=np.float64)[faces]
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        p = np.asarray(points[s : s + chunk], dtype=np.float64)[:, None, None, :]
        r = tri[None] - p  # (c, m, 3, 3)
        ln = np.linalg.norm(r, axis=3)
        a, b, c = r[..., 0, :], r[..., 1, :], r[..., 2, :]
        la, lb, lc = ln[..., 0], ln[..., 1], ln[..., 2]
        num = np.einsum("...i,...i", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("...i,...i", a, b) * lc
            + np.einsum("...i,...i", b, c) * la
            + np.einsum("...i,...i", c, a) * lb
        )
        out[s : s + chunk] = np.arctan2(num, den).sum(axis=1) / (2.0 * np.pi)
    return out


def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (n, 3) float64 of an outward mesh."""
    v = np.asarray(verts, dtype=np.float64)
    tri = v[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    vn = np.zeros_like(v)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
