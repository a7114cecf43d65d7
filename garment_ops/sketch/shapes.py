"""Analytic and cloth-like triangle meshes for tests, benchmarks and demos.

All meshes are in metres, z up, the front facing -y (the frontal camera's side),
with outward-facing normals (right-hand winding). Each function returns
``(verts (n, 3) float64, faces (m, 3) int64)``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["grid_mesh", "sphere", "torus", "tube", "fold_cylinder", "skirt", "cusick_drape", "rotate_x"]


def grid_mesh(
    point: Callable[[np.ndarray, np.ndarray], np.ndarray],
    nu: int,
    nv: int,
    wrap_u: bool = False,
    wrap_v: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate a parametric surface ``point(u, v) -> (..., 3)`` on [0, 1]^2.

    u is sampled with ``nu`` columns, v with ``nv`` rows; a wrapped direction
    has no duplicate seam. Winding follows d/du x d/dv.
    """
    u = np.arange(nu) / nu if wrap_u else np.linspace(0.0, 1.0, nu)
    v = np.arange(nv) / nv if wrap_v else np.linspace(0.0, 1.0, nv)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    verts = np.asarray(point(uu, vv), dtype=np.float64).reshape(-1, 3)
    iu = np.arange(nu if wrap_u else nu - 1)
    iv = np.arange(nv if wrap_v else nv - 1)
    a_u, a_v = np.meshgrid(iu, iv, indexing="ij")
    b_u = (a_u + 1) % nu
    b_v = (a_v + 1) % nv
    i00 = a_u * nv + a_v
    i10 = b_u * nv + a_v
    i01 = a_u * nv + b_v
    i11 = b_u * nv + b_v
    faces = np.concatenate(
        [np.stack([i00, i10, i11], -1).reshape(-1, 3), np.stack([i00, i11, i01], -1).reshape(-1, 3)]
    )
    return verts, faces.astype(np.int64)


def sphere(radius: float = 1.0, n: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere with ``n`` rings and ``2n`` segments (poles merged)."""
    from scipy.spatial import ConvexHull

    verts, _ = grid_mesh(
        lambda u, v: np.stack(
            [
                np.sin(np.pi * v) * np.cos(2 * np.pi * u),
                np.sin(np.pi * v) * np.sin(2 * np.pi * u),
                np.cos(np.pi * v),
            ],
            -1,
        ),
        2 * n,
        n + 1,
        wrap_u=True,
    )
    verts = np.unique(np.round(verts, 12), axis=0)
    hull = ConvexHull(verts)
    faces = hull.simplices.astype(np.int64)
    # Orient outwards.
    c = verts[faces].mean(axis=1)
    nrm = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    flip = np.einsum("ij,ij->i", nrm, c) < 0
    faces[flip] = faces[flip][:, ::-1]
    return verts * radius, faces


def torus(major: float = 1.0, minor: float = 0.35, n_major: int = 96, n_minor: int = 48):
    """A torus whose axis is the view axis y (seen from the front as a ring)."""

    def pt(u, v):
        a, b = 2 * np.pi * u, 2 * np.pi * v
        rr = major + minor * np.cos(b)
        return np.stack([rr * np.cos(a), -minor * np.sin(b), rr * np.sin(a)], -1)

    return grid_mesh(pt, n_major, n_minor, wrap_u=True, wrap_v=True)


def tube(
    radius: Callable[[np.ndarray, np.ndarray], np.ndarray] | float = 0.2,
    height: float = 0.6,
    n_around: int = 96,
    n_along: int = 40,
    top: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """An open tube around the z axis from ``top`` down to ``top - height``.

    radius: a constant or ``r(theta, t)`` with theta the azimuth from +x and
    t in [0, 1] from the top (0) to the bottom (1).
    """

    def pt(u, v):
        th = 2 * np.pi * u
        r = radius(th, v) if callable(radius) else np.full_like(th, float(radius))
        return np.stack([r * np.cos(th), r * np.sin(th), top - height * v], -1)

    verts, faces = grid_mesh(pt, n_around, n_along, wrap_u=True)
    return verts, faces[:, ::-1].copy()  # d/dtheta x d/dt points inwards: flip


def fold_cylinder(
    k: int = 8,
    radius: float = 0.2,
    amplitude: float = 0.03,
    height: float = 0.5,
    phase: float = -np.pi / 2,
    n_around: int = 192,
    n_along: int = 24,
) -> tuple[np.ndarray, np.ndarray]:
    """An open cylinder with ``k`` sinusoidal folds: r = R + a cos(k (theta - phase)).

    The default phase puts a fold ridge at the front centre (theta = -pi/2).
    """
    return tube(
        lambda th, t: radius + amplitude * np.cos(k * (th - phase)),
        height=height,
        n_around=n_around,
        n_along=n_along,
    )


def skirt(
    waist: float = 0.14,
    hem: float = 0.30,
    length: float = 0.6,
    folds: int = 9,
    depth: float = 0.035,
    n_around: int = 160,
    n_along: int = 48,
    seed: int | None = 0,
    hem_wave: float = 0.0,
    noise: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """A skirt-like open cone whose sinusoidal folds deepen towards the hem.

    waist, hem: radii in metres; length: waist-to-hem height; folds: number of
    folds around; depth: fold amplitude at the hem. ``seed`` varies the fold
    phases and amplitudes a little (None: perfectly regular). hem_wave: the hem
    rises by up to this much (m) on the fold ridges, as a draped hem does;
    noise: Gaussian vertex noise (m), like a simulation's small wrinkles.
    """
    rng = np.random.default_rng(seed)
    jitter = rng.uniform(-0.4, 0.4, size=3) if seed is not None else np.zeros(3)

    def fold(th):
        return np.cos(folds * th + jitter[1] + 0.6 * np.sin(th + jitter[2]))

    def r(th, t):
        flare = waist + (hem - waist) * t**0.8
        amp = depth * t**1.5 * (1.0 + 0.4 * np.sin(2 * th + jitter[0]))
        return flare + amp * fold(th)

    verts, faces = tube(r, height=length, n_around=n_around, n_along=n_along, top=0.0)
    if hem_wave:
        th = np.arctan2(verts[:, 1], verts[:, 0])
        t = -verts[:, 2] / length
        verts[:, 2] += hem_wave * t**3 * fold(th)
    if noise:
        verts = verts + np.random.default_rng(None if seed is None else seed + 1).normal(0.0, noise, verts.shape)
    return verts, faces


def cusick_drape(
    disk: float = 0.09, drop: float = 0.1, folds: int = 6, depth: float = 0.025, n_around: int = 192, n_rings: int = 40
) -> tuple[np.ndarray, np.ndarray]:
    """A Cusick drape test: a circular specimen lying on a disk, hanging in folds.

    disk: support radius (m); drop: the hanging length; folds: number of
    folds; depth: their amplitude at the free edge. The top is flat (seen
    edge-on by the frontal camera).
    """

    def pt(u, v):
        th = 2 * np.pi * u
        rad = disk * np.minimum(v / 0.4, 1.0)  # the flat part on the disk
        s = np.clip((v - 0.4) / 0.6, 0.0, 1.0) * drop  # arc length down the side
        a = 1.35  # the cloth leaves the disk horizontally and bends to hang
        rr = rad + (drop / a) * np.sin(a * s / drop) + depth * (s / drop) ** 1.3 * np.cos(folds * th)
        z = -(drop / a) * (1.0 - np.cos(a * s / drop))
        return np.stack([rr * np.cos(th), rr * np.sin(th), z], -1)

    verts, faces = grid_mesh(pt, n_around, n_rings, wrap_u=True)
    # Weld the centre ring (v = 0) into one vertex.
    centre = np.arange(n_around) * n_rings
    remap = np.arange(len(verts))
    remap[centre] = centre[0]
    faces = remap[faces]
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])]
    used, inv = np.unique(faces, return_inverse=True)
    faces = inv.reshape(-1, 3)
    verts = verts[used]
    nz = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])[:, 2]
    if np.mean(nz[: n_around]) < 0:
        faces = faces[:, ::-1]
    return verts, faces.astype(np.int64)


def rotate_x(verts: np.ndarray, degrees: float) -> np.ndarray:
    """Rotate vertices about the x axis; positive degrees tilt +z away from the camera (towards +y)."""
    a = np.deg2rad(degrees)
    c, s = np.cos(a), np.sin(a)
    rot = np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
    return verts @ rot.T
