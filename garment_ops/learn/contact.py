"""Predicted drapes that respect the body: no vertex left inside the collision surface.

A drape decoded from the mesh PCA knows nothing of the body it hangs on: on held-out
designs several per cent of its vertices sit more than 2 mm inside the body, where a
simulated drape has none. :func:`resolve_contact` moves those vertices out to a small
clearance and keeps the shape elsewhere:

1. one exact query of every vertex against the body's collision surface (the mesh the
   simulator collides with, :func:`garment_ops.drape.collision._collision_mesh`, i.e. the
   body's :func:`~garment_ops.body.collision_proxy`): its signed distance and the plane
   through its closest surface point (normal along the distance's gradient);
2. a few rounds of *project, then smooth*: every vertex of the contact band (closer than
   ``clearance_m + band_m``) that lies below ``clearance_m`` above its plane is moved out
   along the plane's normal, and the displacement field is averaged with its mesh
   neighbours (a Laplacian step) inside the band, so a pushed vertex takes its neighbours
   a little way with it instead of leaving a spike; vertices outside the band are never
   moved, so the field falls off to zero at the band's edge;
3. a last projection, and an exact re-query of every moved vertex: one still closer than
   half the clearance (the planes are a linearisation) is pushed out along its new
   closest plane.

The default clearance (4 mm) is where simulated cloth rests on this body (the
simulator's particle radius; the 5th percentile of simulated drapes' distance to the
collision surface is 3-4 mm). The full-resolution body lies at most ~2.5 mm outside its
proxy, so a vertex 4 mm outside the proxy is not more than 2 mm inside the body that
:func:`garment_ops.drape.quality.measure` scores against.

Pure: numpy, scipy and warp (CPU); nothing imports Ray or MLflow.
"""

from __future__ import annotations

import functools
import threading
import weakref
from dataclasses import asdict, dataclass

import numpy as np

from garment_ops.errors import MeshError

INSIDE_DEPTH_M = 0.002
"""A vertex deeper than this inside the body penetrates (the simulator's
:attr:`garment_ops.drape.result.Tolerances.inside_depth_m`)."""


@dataclass(frozen=True)
class ContactSettings:
    """How far out, how wide and how smooth the resolution is."""

    clearance_m: float = 0.004
    """Vertices end at least this far outside the collision surface (metres)."""
    band_m: float = 0.04
    """Vertices farther than ``clearance_m + band_m`` from the surface never move (metres)."""
    iterations: int = 10
    """Rounds of project-then-smooth."""
    smoothing: float = 0.8
    """Weight of the neighbours' mean in each smoothing step, in [0, 1)."""

    def __post_init__(self) -> None:
        if not (0.0 <= self.clearance_m <= 0.05 and 0.0 <= self.band_m <= 0.2):
            raise MeshError(f"contact clearance must be in [0, 0.05] m and band in [0, 0.2] m, "
                            f"got {self.clearance_m}, {self.band_m}")
        if not (isinstance(self.iterations, int) and 1 <= self.iterations <= 100 and 0.0 <= self.smoothing < 1.0):
            raise MeshError(f"contact iterations must be 1..100 and smoothing in [0, 1), "
                            f"got {self.iterations}, {self.smoothing}")


@dataclass(frozen=True)
class ContactReport:
    """What :func:`resolve_contact` did to one drape (distances to the collision surface)."""

    vertices: int
    moved: int
    """Vertices displaced by more than 0.1 mm."""
    inside_before: int
    """Vertices more than 2 mm inside, before."""
    inside_after: int
    """The same, after."""
    max_depth_before_mm: float
    """Deepest penetration before (0 when nothing is inside), mm."""
    max_depth_after_mm: float
    max_move_mm: float
    """Largest displacement of a vertex, mm."""

    def to_dict(self) -> dict:
        return asdict(self)


class CollisionSurface:
    """One body's collision surface, ready for queries: the proxy mesh (float32 metres,
    int32 faces) and its warp BVH, built once (about a millisecond) and read-only after."""

    def __init__(self, verts: np.ndarray, faces: np.ndarray):
        import warp as wp

        _quiet_warp()  # its banner and load messages would land in a --json answer's stdout
        self.verts = np.ascontiguousarray(verts, np.float32)
        self.faces = np.ascontiguousarray(faces, np.int32)
        self._centre_y = float(0.5 * (self.verts[:, 1].min() + self.verts[:, 1].max()))
        key = (len(self.verts), self.faces.tobytes())
        spare = _take_spare(key)
        if spare is not None:
            # a BVH of the same triangles, no longer used: refitted to these points (~0.1 ms;
            # building one costs ~2.5 ms, most of a new body's surface). The tree's bounds
            # are recomputed, so every query is as exact as on a fresh build.
            self._points, self._mesh = spare
            self._points.assign(self.verts)
            self._mesh.refit()
        else:
            self._points = wp.array(self.verts, dtype=wp.vec3, device="cpu")
            self._mesh = wp.Mesh(points=self._points, indices=wp.array(self.faces.reshape(-1), dtype=wp.int32, device="cpu"))
        # when this surface is gone (no caller holds it), its BVH is spare for the next body
        weakref.finalize(self, _give_spare, key, self._points, self._mesh)

    def query(self, points: np.ndarray, max_dist: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Signed distance (p,) metres (negative inside; ``max_dist`` when farther), and the
        plane through each closest point: unit normals (p, 3) and offsets (p,)."""
        import warp as wp

        from .contact_kernels import closest_plane_kernel

        n = len(points)
        if n == 0:
            return np.zeros(0), np.zeros((0, 3)), np.zeros(0)
        pts = wp.array(np.ascontiguousarray(points, np.float32), dtype=wp.vec3, device="cpu")
        dist = wp.empty(n, dtype=float, device="cpu")
        normal = wp.empty(n, dtype=wp.vec3, device="cpu")
        offset = wp.empty(n, dtype=float, device="cpu")
        wp.launch(closest_plane_kernel, dim=n, inputs=[self._mesh.id, pts, float(max_dist), self._centre_y],
                  outputs=[dist, normal, offset], device="cpu")
        return (dist.numpy().astype(np.float64), normal.numpy().astype(np.float64),
                offset.numpy().astype(np.float64))


_SPARES: dict[tuple, list] = {}
_SPARES_LOCK = threading.Lock()
_MAX_SPARES = 4
"""Per (vertex count, faces): warp meshes of surfaces nobody holds any more, at most this many."""


def _take_spare(key: tuple):
    with _SPARES_LOCK:
        pool = _SPARES.get(key)
        return pool.pop() if pool else None


def _give_spare(key: tuple, points, mesh) -> None:
    with _SPARES_LOCK:
        pool = _SPARES.setdefault(key, [])
        if len(pool) < _MAX_SPARES:
            pool.append((points, mesh))


def _quiet_warp() -> None:
    import warp as wp

    wp.config.quiet = True
    if hasattr(wp, "LOG_WARNING"):  # Warp 1.19 logs through log_level
        wp.config.log_level = wp.LOG_WARNING
    wp.init()


def collision_surface(body) -> CollisionSurface:
    """The collision surface the simulator uses for ``body``, a shape-space
    :class:`~garment_ops.body.Body`: its collision proxy (what
    :func:`garment_ops.drape.collision._collision_mesh` returns for one; another body is a
    MeshError)."""
    from garment_ops.body import collision_proxy

    return CollisionSurface(*collision_proxy(body))


@functools.lru_cache(maxsize=32)
def _surface_of(key: tuple) -> CollisionSurface:
    from garment_ops.body import make_body

    return collision_surface(make_body(np.array(key, np.float64)))


def body_surface(betas) -> CollisionSurface:
    """The collision surface of the body of shape ``betas`` ((10,) in the box), cached for
    the 32 most recent shapes (betas rounded to 1e-6)."""
    from garment_ops.body import validate_betas

    b = validate_betas(betas)
    return _surface_of(tuple(float(x) for x in np.round(b, 6)))


@functools.lru_cache(maxsize=16)
def _neighbour_mean(faces_bytes: bytes, n: int):
    """(n, n) CSR matrix: row i averages the mesh neighbours of vertex i (zero row when none)."""
    from scipy.sparse import csr_matrix

    f = np.frombuffer(faces_bytes, np.int64).reshape(-1, 3)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    rows, cols = np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])
    deg = np.bincount(rows, minlength=n).astype(np.float64)
    w = 1.0 / np.maximum(deg[rows], 1.0)
    return csr_matrix((w, (rows, cols)), shape=(n, n))


def _checked(verts, faces) -> tuple[np.ndarray, np.ndarray]:
    try:
        v = np.asarray(verts, dtype=np.float64)
        f = np.asarray(faces)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"drape verts must be an (n, 3) array of numbers: {exc}") from None
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise MeshError(f"drape verts must be (n, 3) with n >= 1, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise MeshError(f"drape verts contain NaN or inf ({int((~np.isfinite(v)).any(1).sum())} vertices)")
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise MeshError(f"drape faces must be an (m, 3) integer array, got shape {f.shape} of {f.dtype}")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise MeshError(f"drape faces index vertices outside 0..{len(v) - 1}")
    return v, np.ascontiguousarray(f, np.int64)


def resolve_contact(verts, faces, surface: CollisionSurface,
                    settings: ContactSettings = ContactSettings()) -> tuple[np.ndarray, ContactReport]:
    """A drape moved out of its body: no vertex closer than ``settings.clearance_m`` to the
    collision surface ``surface`` (or inside it), vertices far from it untouched.

    verts: (n, 3) metres; faces: (m, 3) int, the drape's triangles (their edges are the
    neighbours the displacement is smoothed over). Returns the new verts (n, 3) float64
    and a :class:`ContactReport`. Bad shapes or non-finite values raise MeshError.
    """
    v, f = _checked(verts, faces)
    s = settings
    reach = s.clearance_m + s.band_m
    sd, nrm, off = surface.query(v, max_dist=reach + 0.01)
    before = -sd
    disp = np.zeros_like(v)
    if np.any(sd < s.clearance_m):
        band = (sd < reach)[:, None]
        avg = _neighbour_mean(f.tobytes(), len(v))
        for k in range(s.iterations):
            # project onto the planes (band only: elsewhere the normal is zero and nothing moves)
            gap = np.maximum(s.clearance_m + off - np.einsum("ij,ij->i", v + disp, nrm), 0.0)
            disp += nrm * np.where(band[:, 0], gap, 0.0)[:, None]
            if k < s.iterations - 1:  # then smooth, inside the band; outside it stays zero
                disp = np.where(band, (1.0 - s.smoothing) * disp + s.smoothing * (avg @ disp), 0.0)
        # the planes linearise the surface: re-query what moved more than a millimetre or
        # started too close, push out what is still closer than half the clearance
        idx = np.flatnonzero((sd < s.clearance_m) | (np.einsum("ij,ij->i", disp, disp) > 1e-6))
        for _ in range(3):
            sd2, n2, _ = surface.query(v[idx] + disp[idx], max_dist=reach + 0.01)
            sd[idx] = sd2
            close = sd2 < 0.5 * s.clearance_m
            if not close.any():
                break
            disp[idx[close]] += n2[close] * (s.clearance_m - sd2[close])[:, None]
            idx = idx[close]
        else:
            sd[idx] = surface.query(v[idx] + disp[idx], max_dist=reach + 0.01)[0]
    move = np.linalg.norm(disp, axis=1)
    rep = ContactReport(
        vertices=len(v), moved=int(np.sum(move > 1e-4)),
        inside_before=int(np.sum(before > INSIDE_DEPTH_M)), inside_after=int(np.sum(-sd > INSIDE_DEPTH_M)),
        max_depth_before_mm=round(1000.0 * max(0.0, float(before.max())), 2),
        max_depth_after_mm=round(1000.0 * max(0.0, float(-sd.min())), 2),
        max_move_mm=round(1000.0 * float(move.max()), 2))
    return v + disp, rep


def resolve_drapes(verts, faces, betas, settings: ContactSettings | None = None):
    """:func:`resolve_contact` of one drape, verts (V, 3) on betas (10,), or of a batch,
    verts (n, V, 3) on betas (n, 10) (each on its own body, :func:`body_surface`).
    Returns (verts, ContactReport) or (verts (n, V, 3), [ContactReport] * n)."""
    s = settings or ContactSettings()
    v = np.asarray(verts)
    b = np.asarray(betas, np.float64)
    if v.ndim != 3:  # one drape (resolve_contact says what is wrong with a bad one)
        return resolve_contact(v, faces, body_surface(b), s)
    if b.ndim != 2 or len(b) != len(v):
        raise MeshError(f"a batch of drapes (n, V, 3) needs betas (n, 10), got {v.shape} and {b.shape}")
    out = [resolve_contact(v[i], faces, body_surface(b[i]), s) for i in range(len(v))]
    return np.stack([o[0] for o in out]), [o[1] for o in out]


def inside_shares(drapes: dict, betas, depth: float = INSIDE_DEPTH_M) -> dict:
    """Share of each drape's vertices more than ``depth`` metres inside the full-resolution
    body, the figure :func:`garment_ops.drape.quality.measure` scores (the same signed
    distance: closest point, sign from the angle-weighted normal). ``drapes``: name ->
    (n, V, 3) metres, all on the bodies ``betas`` (n, 10); each body is built once for all.
    Returns name -> (n,) float64."""
    from garment_ops.body import make_body

    b = np.atleast_2d(np.asarray(betas, np.float64))
    out = {k: np.zeros(len(b)) for k in drapes}
    for i in range(len(b)):
        body = make_body(b[i])
        full = CollisionSurface(body.verts, body.faces)
        for k, v in drapes.items():
            out[k][i] = float(np.mean(full.query(np.asarray(v[i]), max_dist=1.0)[0] < -depth))
    return out


def warm_up() -> None:
    """Start warp and load (or, on a fresh machine, compile: seconds) the query kernel, and
    build the mean body's surface, so that the first request does not pay for them."""
    body_surface(np.zeros(10)).query(np.zeros((1, 3)))
