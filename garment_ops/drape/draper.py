"""The drape loop and the long-lived :class:`Draper`.

builder -> model -> states -> solver: :func:`~garment_ops.drape.builder.build_model`
builds a Newton model from the sewn, placed garment and the collision body; the
loop steps SolverStyle3D and swaps two states until the cloth is static (low
speed *and* a shape that stopped changing over a window of frames), the time
budget runs out, or the frame limit is reached. A failed attempt is retried
once with a gentler setting (half the time step, more iterations).

One :class:`Draper` per process (per core): Warp compiles and loads its kernels
on first use; a warm Draper drapes many samples in a row without paying that
again, and caches collision proxies and depth maps per body.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import time
from dataclasses import dataclass, replace

import numpy as np

from garment_ops.errors import MeshError

from . import quality as _quality
from .builder import build_model
from .placement import place, sew
from .result import DrapeResult, Quality, Tolerances
from .stiffness import style3d_stiffness


@dataclass(frozen=True)
class DrapeSettings:
    """Solver and settling settings of one attempt."""

    fps: float = 60.0
    """Frames per simulated second (collision detection and settle checks run per frame)."""
    substeps: int = 10
    """Solver steps per frame: dt = 1 / (fps * substeps)."""
    iterations: int = 2
    """Style3D non-linear iterations per step."""
    linear_iterations: int = 10
    """PCG iterations per non-linear iteration."""
    min_frames: int = 12
    max_frames: int = 90
    settle_window: int = 6
    """Frames over which the shape must have stopped changing."""
    settle_mean_speed: float = 0.02
    """m/s."""
    settle_motion_m: float = 0.004
    """Largest vertex displacement over the settle window, metres."""
    budget_s: float = 90.0
    """Wall-clock budget of one attempt, seconds."""
    gap_m: float = 0.015
    """Distance of the placed cloth from the body, metres."""
    contact_ke: float = 1.0e3
    contact_kd: float = 1.0e-2
    contact_mu: float = 0.5
    contact_gap_m: float = 0.012
    """Soft-contact detection distance added to the particle radius."""
    particle_radius_m: float = 0.004
    self_collision: bool = True

    def gentler(self) -> "DrapeSettings":
        """The retry setting: half the time step, two more iterations, longer budget."""
        return replace(
            self,
            substeps=self.substeps * 2,
            iterations=self.iterations + 2,
            budget_s=self.budget_s * 1.5,
            max_frames=int(self.max_frames * 1.5),
        )


def _body_arrays(body) -> tuple[np.ndarray, np.ndarray]:
    """(verts (k, 3) float64, faces (f, 3) int64) of a body, validated."""
    try:
        v = np.asarray(body.verts, dtype=np.float64)
        f = np.asarray(body.faces, dtype=np.int64)
    except (AttributeError, TypeError, ValueError) as exc:
        raise MeshError(f"body has no usable verts/faces arrays: {exc}") from exc
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4:
        raise MeshError(f"body verts must be (k, 3) with k >= 4, got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 4:
        raise MeshError(f"body faces must be (f, 3) with f >= 4, got {f.shape}")
    if not np.all(np.isfinite(v)):
        raise MeshError("body verts contain NaN or inf")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError("body faces index vertices that do not exist")
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    if area.sum() <= 1e-6:
        raise MeshError("body mesh has no area")
    if np.ptp(v, axis=0).max() > 5.0:
        raise MeshError("body mesh is larger than 5 m: not a body in metres")
    return v, f


def _collision_mesh(body, verts: np.ndarray, faces: np.ndarray, target_faces: int = 8000) -> tuple[np.ndarray, np.ndarray]:
    """The body's own collision proxy when it has one, else a decimated copy."""
    try:
        from garment_ops.body import Body, collision_proxy
    except ImportError:  # pragma: no cover - the body package is part of the core
        Body = collision_proxy = None
    if Body is not None and isinstance(body, Body):
        try:
            cv, cf = collision_proxy(body)
            cv, cf = np.asarray(cv, np.float64), np.asarray(cf, np.int64)
            if np.all(np.isfinite(cv)) and cf.max() < len(cv):
                return cv, cf
        except (IndexError, ValueError):
            pass
    if len(faces) <= target_faces * 1.2:
        return verts, faces
    import trimesh

    m = trimesh.Trimesh(verts, faces, process=False)
    d = m.simplify_quadric_decimation(face_count=target_faces)
    return np.asarray(d.vertices, np.float64), np.asarray(d.faces, np.int64)


def quiet_warp() -> None:
    """Silence Warp's load/compile messages (``wp.config.quiet`` in older Warp,
    ``log_level`` in 1.19) and initialise it."""
    import warp as wp

    wp.config.quiet = True
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING
    wp.init()


class Draper:
    """A long-lived simulator: compiles kernels once, drapes many samples."""

    def __init__(self, settings: DrapeSettings | None = None, tolerances: Tolerances | None = None):
        import warp as wp

        quiet_warp()
        self.settings = settings or DrapeSettings()
        self.tolerances = tolerances or Tolerances()
        self.compile_seconds = 0.0
        self._warm = False
        self._proxy_cache: dict = {}

    # ------------------------------------------------------------------ warm-up
    def warm_up(self) -> float:
        """Compile/load every kernel with a tiny drape; returns its seconds."""
        if self._warm:
            return 0.0
        t0 = time.perf_counter()
        sample, body = _tiny_scene()
        self._warm = True  # the tiny drape itself must not recurse
        self._attempt(sample, body, replace(self.settings, min_frames=1, max_frames=1, substeps=1), *self._prepare(sample, body))
        self.compile_seconds = time.perf_counter() - t0
        return self.compile_seconds

    # ------------------------------------------------------------------ main API
    def drape(self, sample, body, *, settings: DrapeSettings | None = None, retry: bool = True) -> DrapeResult:
        """Drape ``sample`` (a PatternSample) on ``body`` (``.verts``, ``.faces``
        metres). Never raises for a bad body or a failed simulation: the result
        carries status "failed" and a reason code."""
        compile_s = self.warm_up() if not self._warm else 0.0
        settings = settings or self.settings
        faces = np.asarray(sample.mesh.faces, np.int32)
        uv = np.asarray(sample.mesh.uv, np.float32)
        t0 = time.perf_counter()
        try:
            prep = self._prepare(sample, body)
        except (MeshError, ValueError, IndexError, TypeError) as exc:
            return DrapeResult(
                sample.garment_type, "failed", "build_error", None, faces, uv, Quality(),
                seconds=time.perf_counter() - t0, compile_seconds=compile_s, attempts=0,
                settings=dataclasses.asdict(settings), message=str(exc),
            )
        history = []
        result = None
        for attempt, s in enumerate((settings, settings.gentler()) if retry else (settings,)):
            result = self._attempt(sample, body, s, *prep)
            history.append({"settings": dataclasses.asdict(s), "status": result.status, "reason": result.reason,
                            "frames": result.frames, "seconds": result.seconds})
            if result.ok or result.reason == "build_error":
                break
        result.attempts = len(history)
        result.history = history
        result.seconds = time.perf_counter() - t0
        result.compile_seconds = compile_s
        return result

    # ------------------------------------------------------------------ pieces
    def _prepare(self, sample, body):
        verts, faces = _body_arrays(body)
        key = (id(body), verts.shape, float(verts.sum()))
        if key not in self._proxy_cache:
            self._proxy_cache.clear()
            self._proxy_cache[key] = _collision_mesh(body, verts, faces)
        cv, cf = self._proxy_cache[key]
        sewn = sew(sample)
        return verts, faces, cv, cf, sewn

    def _attempt(self, sample, body, s: DrapeSettings, verts, faces, cv, cf, sewn) -> DrapeResult:
        import newton
        from newton.solvers import SolverStyle3D

        t0 = time.perf_counter()
        tfaces = np.asarray(sample.mesh.faces, np.int32)
        uv = np.asarray(sample.mesh.uv, np.float32)
        x0, gap_before = place(sample, sewn, verts, gap=s.gap_m)
        material = sample.material
        try:
            model = build_model(
                sewn, x0, cv, cf, style3d_stiffness(material),
                particle_radius=s.particle_radius_m, contact_ke=s.contact_ke, contact_kd=s.contact_kd,
                contact_mu=s.contact_mu,
            )
            with contextlib.redirect_stdout(io.StringIO()):  # "precompute() took ..."
                solver = SolverStyle3D(model, config=SolverStyle3D.Config(iterations=s.iterations, linear_iterations=s.linear_iterations))
            if not s.self_collision:
                solver.collision.stiff_vf = solver.collision.stiff_ee = solver.collision.stiff_ef = 0.0
            pipe = newton.CollisionPipeline(model, soft_contact_gap=s.contact_gap_m)
            contacts = pipe.contacts()
        except (ValueError, RuntimeError, IndexError) as exc:
            return DrapeResult(sample.garment_type, "failed", "build_error", None, tfaces, uv, Quality(),
                               seconds=time.perf_counter() - t0, settings=dataclasses.asdict(s), message=str(exc))
        s0, s1, control = model.state(), model.state(), model.control()
        dt = 1.0 / (s.fps * s.substeps)
        window = [s0.particle_q.numpy().astype(np.float64)]
        settled = False
        timed_out = False
        exploded = False
        frames = 0
        for frame in range(s.max_frames):
            pipe.collide(s0, contacts)
            for _ in range(s.substeps):
                s0.clear_forces()
                solver.step(s0, s1, control, contacts, dt)
                s0, s1 = s1, s0
            frames = frame + 1
            q = s0.particle_q.numpy().astype(np.float64)
            if not np.all(np.isfinite(q)) or np.ptp(q, axis=0).max() > self.tolerances.explode_extent_m:
                exploded = True
                break
            window.append(q)
            if len(window) > s.settle_window + 1:
                window.pop(0)
            if frames >= s.min_frames and len(window) == s.settle_window + 1:
                qd = s0.particle_qd.numpy()
                motion = float(np.linalg.norm(window[-1] - window[0], axis=1).max())
                if np.linalg.norm(qd, axis=1).mean() < s.settle_mean_speed and motion < s.settle_motion_m:
                    settled = True
                    break
            if time.perf_counter() - t0 > s.budget_s:
                timed_out = True
                break
        q = s0.particle_q.numpy().astype(np.float64)
        qd = s0.particle_qd.numpy().astype(np.float64)
        motion = float(np.linalg.norm(window[-1] - window[0], axis=1).max()) if len(window) > 1 else float("inf")
        tol = self.tolerances
        qual = _quality.measure(sample, sewn, x0, q, qd, motion, verts, faces, gap_before, tol) if not exploded else Quality(finite=bool(np.all(np.isfinite(q))), seam_gap_before_weld_m=gap_before)
        if exploded:
            qual.finite = qual.finite and True
            qual.extent_m = float(np.nanmax(np.ptp(q, axis=0))) if np.any(np.isfinite(q)) else float("inf")
            reason = "exploded"
        else:
            reason = _quality.classify(qual, tol, settled)
            if reason == "not_static" and timed_out:
                reason = "timeout"
        out = q[sewn.weld].astype(np.float32) if np.all(np.isfinite(q)) else q[sewn.weld].astype(np.float32)
        return DrapeResult(
            garment_type=sample.garment_type,
            status="ok" if reason is None else "failed",
            reason=reason,
            verts=out,
            faces=tfaces,
            uv=uv,
            quality=qual,
            frames=frames,
            sim_time_s=frames / s.fps,
            seconds=time.perf_counter() - t0,
            settings=dataclasses.asdict(s),
        )


def _tiny_scene():
    """Two 10 cm squares sewn along one edge over a box: compiles every kernel."""
    from types import SimpleNamespace as NS

    import trimesh

    g = np.linspace(0.0, 10.0, 3)
    uu, vv = np.meshgrid(g, g + 100.0)
    sq = np.stack([uu.ravel(), vv.ravel()], 1)
    f = []
    for r in range(2):
        for c in range(2):
            a = r * 3 + c
            f += [[a, a + 1, a + 4], [a, a + 4, a + 3]]
    f = np.array(f, np.int32)
    rest = np.concatenate([sq, sq])
    faces = np.concatenate([f, f + 9])
    right = np.array([2, 5, 8])
    left = np.array([0, 3, 6])
    mesh = NS(rest_cm=rest, faces=faces, vertex_panel=np.r_[np.zeros(9, np.int32), np.ones(9, np.int32)], uv=rest / 110.0)

    def placement_cm(gap: float = 10.0):
        p = np.zeros((18, 3))
        p[:9, 0], p[:9, 2], p[:9, 1] = rest[:9, 0], rest[:9, 1], -gap
        p[9:, 0], p[9:, 2], p[9:, 1] = -rest[9:, 0] + 10.0, rest[9:, 1], gap
        return p

    from garment_ops.patterns.material import Material

    sample = NS(
        garment_type="skirt", measurements=None, material=Material(), mesh=mesh,
        panels=[NS(name="a", side="front", outline=np.arange(9)), NS(name="b", side="back", outline=np.arange(9, 18))],
        stitches=[NS(name="s", a=right, b=left + 9, gather=1.0)],
        placement_cm=placement_cm,
    )
    box = trimesh.creation.box(extents=(0.3, 0.2, 0.9))
    box.apply_translation((0.05, 0.0, 0.45))
    body = NS(verts=np.asarray(box.vertices), faces=np.asarray(box.faces))
    return sample, body
