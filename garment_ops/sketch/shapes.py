"""Analytic and cloth-like triangle meshes for tests, benchmarks and demos.

All meshes are in metres, z up, the front facing -y (the frontal camera's side),
with outward-facing normals (right-hand winding). Each function returns
``(verts (n, 3) float64, faces (m, 3) int64)``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["grid_mesh", "sphere", "torus", "tube", "fold_cylinder", "skirt", "rotate_x"]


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
) -> tuple[np.ndarray, np.ndarray]:
    """A skirt-like open cone whose sinusoidal folds deepen towards the hem.

    waist, hem: radii in metres; length: waist-to-hem height; folds: number of
    folds around; depth: fold amplitude at the hem. ``seed`` varies the fold
    phases and amplitudes a little (None: perfectly regular).
    """
    rng = np.random.default_rng(seed)
    jitter = rng.uniform(-0.4, 0.4, size=3) if seed is not None else np.zeros(3)

    def r(th, t):
        flare = waist + (hem - waist) * t**0.8
        amp = depth * t**1.5 * (1.0 + 0.4 * np.sin(2 * th + jitter[0]))
        return flare + amp * np.cos(folds * th + jitter[1] + 0.6 * np.sin(th + jitter[2]))

    return tube(r, height=length, n_around=n_around, n_along=n_along, top=0.0)


def rotate_x(verts: np.ndarray, degrees: float) -> np.ndarray:
    """Rotate vertices about the x axis; positive degrees tilt +z away from the camera (towards +y)."""
    a = np.deg2rad(degrees)
    c, s = np.cos(a), np.sin(a)
    rot = np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
    return verts @ rot.T
