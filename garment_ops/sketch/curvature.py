"""Per-vertex normals, principal curvatures and directions of a triangle mesh.

The estimator is Rusinkiewicz's (2004, "Estimating Curvatures and Their
Derivatives on Triangle Meshes"): a second fundamental form per face fitted by
least squares to the change of the vertex normals along the three edges, then
rotated into each vertex's tangent frame and averaged with area weights.

Sign convention: with outward normals a sphere of radius R has
``k1 = k2 = +1/R`` (convex is positive). Curvatures are in 1/metre when the
vertices are in metres; the estimator is scale-covariant (scaling the mesh by s
scales the curvatures by 1/s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from garment_ops.errors import MeshError

__all__ = ["Curvature", "curvature", "face_normals", "vertex_normals", "check_mesh", "taubin_smooth", "weld"]


@dataclass(frozen=True)
class Curvature:
    """Per-vertex differential quantities of a mesh with ``n`` vertices.

    normals: (n, 3) float64, unit vertex normals (area-weighted face normals).
    k1, k2: (n,) float64, principal curvatures, ``k1 >= k2``, 1/length unit.
    d1, d2: (n, 3) float64, unit principal directions (tangent, orthogonal).
    """

    normals: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    d1: np.ndarray
    d2: np.ndarray

    def radial(self, view: np.ndarray) -> np.ndarray:
        """Radial curvature ``kr = k1 cos^2(phi) + k2 sin^2(phi)`` for a view vector.

        view: (3,) or (n, 3), the direction from the surface towards the eye.
        phi is the angle between d1 and w, the projection of ``view`` onto the
        tangent plane. Where w vanishes (seen head-on) kr is the mean curvature.
        """
        v = np.broadcast_to(np.asarray(view, dtype=np.float64), self.normals.shape)
        a = np.einsum("ij,ij->i", v, self.d1)
        b = np.einsum("ij,ij->i", v, self.d2)
        w2 = a * a + b * b
        safe = w2 > 1e-24
        kr = 0.5 * (self.k1 + self.k2)
        kr = np.where(safe, (self.k1 * a * a + self.k2 * b * b) / np.where(safe, w2, 1.0), kr)
        return kr


def check_mesh(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate and convert a triangle mesh; raise :class:`MeshError` if broken.

    The project's one rule, :func:`garment_ops.io.check_mesh` (shapes, indices,
    finite coordinates within the limits, not degenerate). Returns float64
    verts and int64 faces.
    """
    from garment_ops.io import check_mesh as _check

    return _check(verts, faces)


def face_normals(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals (m, 3) and face areas (m,) (right-hand winding)."""
    p0, p1, p2 = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    cr = np.cross(p1 - p0, p2 - p0)
    area2 = np.linalg.norm(cr, axis=1)
    n = cr / np.maximum(area2, 1e-300)[:, None]
    return n, 0.5 * area2


def _normalize(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-300)


def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (n, 3); isolated vertices get +z."""
    p0, p1, p2 = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    cr = np.cross(p1 - p0, p2 - p0)  # length = 2 * area
    n = np.zeros_like(verts)
    for c in range(3):
        for k in range(3):
            n[:, k] += np.bincount(faces[:, c], weights=cr[:, k], minlength=len(verts))
    length = np.linalg.norm(n, axis=1)
    n[length < 1e-300] = (0.0, 0.0, 1.0)
    return _normalize(n)


def _tangent_frame(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An arbitrary orthonormal tangent frame (u, v) for unit normals n (k, 3)."""
    ref = np.zeros_like(n)
    use_x = np.abs(n[:, 0]) < 0.9
    ref[use_x, 0] = 1.0
    ref[~use_x, 1] = 1.0
    u = _normalize(np.cross(n, ref))
    v = np.cross(n, u)
    return u, v


def curvature(verts: np.ndarray, faces: np.ndarray) -> Curvature:
    """Principal curvatures and directions per vertex (Rusinkiewicz 2004).

    verts: (n, 3) float, any length unit; faces: (m, 3) int, consistently wound.
    Returns a :class:`Curvature`. Vectorised; about 10 ms for 10k faces.
    """
    v, f = check_mesh(verts, faces)
    nv = len(v)
    normals = vertex_normals(v, f)
    fn, area = face_normals(v, f)

    p = v[f]  # (m, 3, 3)
    nrm = normals[f]  # (m, 3, 3)
    # Edge i is opposite corner i, running from corner i+1 to corner i+2.
    e = np.stack([p[:, 2] - p[:, 1], p[:, 0] - p[:, 2], p[:, 1] - p[:, 0]], axis=1)
    dn = np.stack([nrm[:, 2] - nrm[:, 1], nrm[:, 0] - nrm[:, 2], nrm[:, 1] - nrm[:, 0]], axis=1)
    t = _normalize(e[:, 0])
    b = np.cross(fn, t)
    et = np.einsum("mij,mj->mi", e, t)  # (m, 3)
    eb = np.einsum("mij,mj->mi", e, b)
    dnt = np.einsum("mij,mj->mi", dn, t)
    dnb = np.einsum("mij,mj->mi", dn, b)
    # Least squares for II = [[A, B], [B, C]]:
    #   et*A + eb*B = dnt ;  et*B + eb*C = dnb  (three edges, six equations)
    m11 = np.sum(et * et, axis=1)
    m22 = np.sum(et * et + eb * eb, axis=1)
    m33 = np.sum(eb * eb, axis=1)
    m12 = np.sum(et * eb, axis=1)
    m23 = np.sum(et * eb, axis=1)
    r1 = np.sum(et * dnt, axis=1)
    r2 = np.sum(eb * dnt + et * dnb, axis=1)
    r3 = np.sum(eb * dnb, axis=1)
    mat = np.zeros((len(f), 3, 3))
    mat[:, 0, 0], mat[:, 1, 1], mat[:, 2, 2] = m11, m22, m33
    mat[:, 0, 1] = mat[:, 1, 0] = m12
    mat[:, 1, 2] = mat[:, 2, 1] = m23
    rhs = np.stack([r1, r2, r3], axis=1)
    good = area > 1e-30 * max(1.0, float(np.max(area)))
    mat[~good] = np.eye(3)
    rhs[~good] = 0.0
    sol = np.linalg.solve(mat, rhs[..., None])[..., 0]
    fa, fb, fc = sol[:, 0], sol[:, 1], sol[:, 2]

    # Vertex frames and their rotation into each face plane.
    pu, pv = _tangent_frame(normals)
    corner_v = f.reshape(-1)
    fidx = np.repeat(np.arange(len(f)), 3)
    on = normals[corner_v]
    nn = fn[fidx]
    ou, ov = pu[corner_v], pv[corner_v]
    ndot = np.einsum("ij,ij->i", on, nn)
    perp = nn - ndot[:, None] * on
    dperp = (on + nn) / np.maximum(1.0 + ndot, 1e-12)[:, None]
    flip = ndot <= -1.0 + 1e-9
    ru = ou - dperp * np.einsum("ij,ij->i", ou, perp)[:, None]
    rv = ov - dperp * np.einsum("ij,ij->i", ov, perp)[:, None]
    ru[flip], rv[flip] = -ou[flip], -ov[flip]
    tt, bb = t[fidx], b[fidx]
    u1, u2 = np.einsum("ij,ij->i", ru, tt), np.einsum("ij,ij->i", ru, bb)
    v1, v2 = np.einsum("ij,ij->i", rv, tt), np.einsum("ij,ij->i", rv, bb)
    A, B, C = fa[fidx], fb[fidx], fc[fidx]
    e_uu = u1 * u1 * A + 2 * u1 * u2 * B + u2 * u2 * C
    e_uv = u1 * v1 * A + (u1 * v2 + u2 * v1) * B + u2 * v2 * C
    e_vv = v1 * v1 * A + 2 * v1 * v2 * B + v2 * v2 * C
    wgt = np.where(good, area, 0.0)[fidx]
    wsum = np.bincount(corner_v, weights=wgt, minlength=nv)
    wsum = np.maximum(wsum, 1e-300)
    E = np.bincount(corner_v, weights=wgt * e_uu, minlength=nv) / wsum
    Fm = np.bincount(corner_v, weights=wgt * e_uv, minlength=nv) / wsum
    G = np.bincount(corner_v, weights=wgt * e_vv, minlength=nv) / wsum

    # Closed-form eigen-decomposition of [[E, F], [F, G]].
    half_tr = 0.5 * (E + G)
    disc = np.sqrt(0.25 * (E - G) ** 2 + Fm * Fm)
    k1 = half_tr + disc
    k2 = half_tr - disc
    ang = 0.5 * np.arctan2(2.0 * Fm, E - G)
    c, s = np.cos(ang), np.sin(ang)
    d1 = c[:, None] * pu + s[:, None] * pv
    d2 = np.cross(normals, d1)
    return Curvature(normals=normals, k1=k1, k2=k2, d1=d1, d2=d2)


def taubin_smooth(verts: np.ndarray, faces: np.ndarray, iterations: int, lam: float = 0.5, mu: float = -0.53) -> np.ndarray:
    """Taubin's lambda|mu smoothing (uniform Laplacian) without shrinkage.

    Removes noise at the scale of a few edges (simulation jitter) and keeps
    folds that span many edges. Returns new (n, 3) vertices.
    """
    if iterations <= 0:
        return verts
    from scipy.sparse import coo_matrix

    n = len(verts)
    i = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2], faces[:, 1], faces[:, 2], faces[:, 0]])
    j = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0], faces[:, 0], faces[:, 1], faces[:, 2]])
    adj = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
    adj.data[:] = 1.0  # duplicates summed by tocsr: back to a 0/1 adjacency
    deg = np.asarray(adj.sum(axis=1)).ravel()
    inv = 1.0 / np.maximum(deg, 1.0)
    v = np.array(verts, dtype=np.float64)
    for _ in range(int(iterations)):
        for step in (lam, mu):
            v = v + step * ((adj @ v) * inv[:, None] - v)
    return v


def weld(verts: np.ndarray, faces: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than ``tolerance`` x the bounding-box diagonal.

    Meshes written with UVs (``drape.obj``) repeat the vertices along seams;
    unwelded, each seam would be a boundary and break the normals. Faces that
    collapse are dropped. Returns new ``(verts, faces)``.
    """
    if tolerance <= 0 or len(verts) < 2:
        return verts, faces
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    diag = float(np.linalg.norm(verts.max(axis=0) - verts.min(axis=0)))
    pairs = cKDTree(verts).query_pairs(tolerance * max(diag, 1e-300), output_type="ndarray")
    if len(pairs) == 0:
        return verts, faces
    n = len(verts)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    counts = np.bincount(label)
    merged = np.zeros((len(counts), 3))
    for k in range(3):
        merged[:, k] = np.bincount(label, weights=verts[:, k]) / counts
    f = label[faces]
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return merged, f[ok]
