"""The drape loop and the long-lived :class:`Draper`.

builder -> model -> states -> solver: :func:`~garment_ops.drape.builder.build_model`
builds a Newton model from the sewn, placed garment and the collision body; the
loop steps SolverStyle3D and swaps two states: first a soft drape phase (the
cloth falls with lowered stretch while its supports are held, see
:attr:`DrapeSettings.drape_strain`), then the real material until the cloth
is static (low speed *and* a shape that stopped changing over a window of
frames), the time budget runs out, or the frame limit is reached. A failed attempt is retried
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
from .placement import place, push_outside, sew, support_vertices, weld_all, weld_output
from .result import DrapeResult, Quality, Tolerances
from .stiffness import style3d_stiffness


@dataclass(frozen=True)
class DrapeSettings:
    """Solver and settling settings of one attempt."""

    fps: float = 60.0
    """Frames per simulated second (collision detection and settle checks run per frame)."""
    substeps: int = 5
    """Solver steps per frame: dt = 1 / (fps * substeps) (300 Hz by default).

    Measured on a default-resolution skirt: the end shapes at 300 Hz / 3
    iterations and 600 Hz / 2 iterations differ by 7 mm on average (17 mm p95),
    300 Hz and 1200 Hz by 22 mm (53 mm p95): Style3D's fixed matrix damps
    out-of-plane motion at large steps (NOTES.md), so coarser steps settle a
    little early with less sag. The retry halves the step."""
    iterations: int = 3
    """Style3D non-linear iterations per step."""
    linear_iterations: int = 5
    """PCG iterations per non-linear iteration. On the CPU a step's cost is
    mostly Warp's per-launch overhead, and PCG iterations are most of the
    launches: 5 instead of 10 made default skirts ~27 % faster, all still ok,
    the end shapes 1 cm apart on average (the time step changes them as much)."""
    min_frames: int = 12
    max_frames: int = 240
    settle_window: int = 6
    """Frames over which the shape must have stopped changing."""
    settle_mean_speed: float = 0.005
    """m/s. Slack cloth near equilibrium creeps at a steady speed under Style3D's
    fixed matrix (a default skirt at 0.16 mm per frame, ~1 cm/s), so a loose rule
    stops it early: with the earlier 0.02 m/s and 4 mm the 0.5 s quarter-step continuation
    (benchmarks/bench_equilibrium.py) moved default drapes 6.0 / 12.4 mm (skirts,
    median mean / p95; seed 0 13.4 / 29.2), 4.9 / 11.5 (shirts), 4.9 / 9.9
    (kimonos); with 0.005 m/s and 2 mm 4.7 / 10.1 (seed 0 5.2 / 16.5), 2.8 /
    8.1 and 3.8 / 6.3 (issue 12)."""
    settle_motion_m: float = 0.002
    """Largest vertex displacement over the settle window, metres."""
    budget_s: float = 90.0
    """Budget of one attempt in CPU seconds of the simulating process (so a busy
    machine does not change the outcome); the wall clock stops an attempt only at
    ``WALL_FACTOR`` x this plus ``WALL_SLACK_S`` (a safety stop). Running out in any
    phase ends the attempt with reason ``timeout``."""
    gap_m: float = 0.015
    """Distance of the placed cloth from the body, metres."""
    placement_clearance_m: float = 0.006
    """Placed vertices inside the collision body or closer than this are moved this far outside."""
    contact_ke: float = 1.0e3
    contact_kd: float = 1.0e-2
    contact_mu: float = 0.5
    contact_gap_m: float = 0.012
    """Soft-contact detection distance added to the particle radius."""
    particle_radius_m: float = 0.004
    collide_every_step: bool = True
    """Body collision detection before every solver step, not once per frame
    (measured: a kimono sleeve falling onto the arm moved more than the
    1.6 cm contact margin within one frame and passed 3 cm into the elbow)."""
    self_collision: bool = True
    """Cloth self-collision, for every garment type. Sleeves over the
    bodice start tangled without it, and flared skirts falling as soft cloth
    fold onto themselves (3 of 8 random skirts failed self_intersection
    without it). Costs ~40 % of a step with its broad phase once per frame."""
    sew_stiffness: float = 0.25
    """Sewing springs: stiffness as a fraction of the explicit limit m / dt^2 of the lighter copy."""
    sew_damping: float = 0.5
    """Sewing springs: damping as a fraction of m / dt."""
    sew_speed: float = 0.5
    """Sewing springs: their rest length shrinks from the placed gap to zero at this speed, m/s."""
    sew_close_m: float = 0.004
    """Sewing ends (and the seams are welded) when every spring-sewn gap is below this..."""
    sew_max_frames: int = 40
    """... or after this many frames."""
    drape_stretch: float | None = None
    """A fixed stretch stiffness of the soft drape phase, N/m, instead of the
    :attr:`drape_strain` rule (None: the rule). Until issue 12 the recipe was a
    fixed 10 N/m for 30 frames: a default skirt hung ~9 % long under it and a
    Cusick specimen of chiffon-like cloth draped like a stiff woven (DC 62 %)."""
    drape_strain: float | None = 0.02
    """Strain the soft drape phase lets the cloth hang at under its own weight
    (None, with :attr:`drape_stretch` None too: no soft phase).

    Style3D's fixed system matrix holds slack cloth in its placed shape: it
    resists out-of-plane motion as if it were stretching, by a factor that
    grows with the membrane stiffness, so a flared hem that must buckle into
    folds to fall stays a rigid cone (a hanging 1 m trapezoid of 950 N/m cloth
    did not move in 2 s at 300 Hz and drooped 4 cm at 2400 Hz). So the cloth
    first falls for :attr:`drape_frames` frames with its stretch and shear
    scaled down (bend unchanged: the folds form under the real bending
    rigidity) while the vertices it hangs from are held
    (:func:`~garment_ops.drape.placement.support_vertices`), then settles
    with the real material, unpinned, until static. The end state is an
    equilibrium of the real material; the soft phase is only the path to it.

    The soft stiffness is ``rho * g * L / drape_strain`` N/m (:func:`soft_stretch`),
    ``L`` the farthest any vertex is from a support, so the cloth hangs about
    this strain long whatever its size and mesh: 34-57 N/m on default garments,
    4.4 N/m on a Cusick specimen's 6 cm overhang. Cloth hung too soft comes out
    stretched and must contract under the real material, which Style3D does
    slowly out of plane; too stiff, it does not fall. Measured (issue 12): the
    Cusick test then gives DC 22 % (chiffon-like bend) to 82 % (denim-like),
    6-9 folds, within 0.9 points at half the time step at both ends; default
    drapes continued 0.5 s at a quarter step move 4.2 / 10.6 mm (skirts, median
    mean / p95), 4.3 / 8.1 (shirts), 2.3 / 5.4 (kimonos), with the stricter static
    rule (``settle_mean_speed=0.005, settle_motion_m=0.002, max_frames=240``)."""
    drape_frames: int = 60
    """Frames of the soft drape phase (1 s at the default 60 frames per second)."""
    drape_hold_frames: int = 0
    """Frames of the real material with the supports still held, between the soft
    phase and the release: soft cloth that hung stretched contracts while its
    supports cannot slide. Measured (default skirt, seed 0, 0.5 s quarter-step
    continuation, mean / p95): 6 frames after a 60-frame fall at 10 N/m 7.4 /
    18.7 mm (13.4 / 29.2 for the earlier 10 N/m, 30-frame recipe), after one at 30 N/m 7.9 / 16.5
    (5.5 / 12.9 without), so it is off by default."""
    relax_stretch: float | None = None
    """Stretch stiffness of a relax phase between the soft fall and the real
    material, N/m (None: no such phase): the cloth, free, settles at this
    stiffness (stretch and shear scaled as in the soft phase) for up to
    :attr:`relax_frames` frames or until static. Style3D's matrix slows the
    out-of-plane creep towards equilibrium in proportion to the membrane
    stiffness, while the last few per cent of in-plane contraction left for the
    real material is what its matrix handles well. Measured (default skirt,
    seed 0, as :attr:`drape_hold_frames`): 100 N/m for up to 40 frames 9.2 /
    22.9 mm, so it is off by default."""
    relax_frames: int = 0
    """Most frames of the relax phase."""
    equilibrium_frames: int = 3
    """Frames of the equilibrium check (0: none): the end state is continued with
    the same model and material at a quarter of the time step
    (:data:`EQUILIBRIUM_STEP_DIVISOR`) and its displacement is reported in the
    quality figures (``equilibrium_mean_m``, ``equilibrium_p95_m``), which
    :class:`~garment_ops.drape.result.Tolerances` gate (5 / 15 mm): a drape that
    still moves is ``not_static``. The returned drape is the end state before the
    check. 0 turns the check and its gate off."""

    def __post_init__(self) -> None:
        check_settings(self)

    def gentler(self) -> "DrapeSettings":
        """The retry setting: half the time step, two more iterations, longer budget."""
        return replace(
            self,
            substeps=self.substeps * 2,
            iterations=self.iterations + 1,
            self_collision=True,
            budget_s=self.budget_s * 1.5,
            max_frames=int(self.max_frames * 1.5),
        )


EQUILIBRIUM_STEP_DIVISOR = 4
"""The equilibrium check runs at dt / EQUILIBRIUM_STEP_DIVISOR."""

WALL_FACTOR = 4.0
"""An attempt stops by the wall clock at WALL_FACTOR x its CPU budget + WALL_SLACK_S."""
WALL_SLACK_S = 30.0

SETTING_RANGES: dict = {
    # name: (type, low, high, low excluded); type "int", "float", "bool" or "float?" (a number or None)
    "fps": ("float", 1.0, 10_000.0, False),
    "substeps": ("int", 1, 10_000, False),
    "iterations": ("int", 1, 1_000, False),
    "linear_iterations": ("int", 1, 1_000, False),
    "min_frames": ("int", 0, 1_000_000, False),
    "max_frames": ("int", 1, 1_000_000, False),
    "settle_window": ("int", 1, 10_000, False),
    "settle_mean_speed": ("float", 0.0, 100.0, True),
    "settle_motion_m": ("float", 0.0, 10.0, True),
    "budget_s": ("float", 0.0, 1.0e6, True),
    "gap_m": ("float", 0.0, 1.0, False),
    "placement_clearance_m": ("float", 0.0, 0.5, False),
    "contact_ke": ("float", 0.0, 1.0e9, True),
    "contact_kd": ("float", 0.0, 1.0e6, False),
    "contact_mu": ("float", 0.0, 10.0, False),
    "contact_gap_m": ("float", 0.0, 1.0, False),
    "particle_radius_m": ("float", 0.0, 0.1, True),
    "collide_every_step": ("bool", None, None, False),
    "self_collision": ("bool", None, None, False),
    "sew_stiffness": ("float", 0.0, 10.0, True),
    "sew_damping": ("float", 0.0, 10.0, False),
    "sew_speed": ("float", 0.0, 100.0, True),
    "sew_close_m": ("float", 0.0, 1.0, True),
    "sew_max_frames": ("int", 0, 1_000_000, False),
    "drape_strain": ("float?", 0.0, 1.0, True),
    "drape_stretch": ("float?", 0.0, 1.0e6, True),
    "drape_frames": ("int", 0, 1_000_000, False),
    "drape_hold_frames": ("int", 0, 1_000_000, False),
    "relax_stretch": ("float?", 0.0, 1.0e6, True),
    "relax_frames": ("int", 0, 1_000_000, False),
    "equilibrium_frames": ("int", 0, 1_000_000, False),
}
"""Type and range of every :class:`DrapeSettings` field (a build config's ``drape``
overrides are checked against it; a test keeps it complete)."""


def check_settings(s) -> None:
    """Raise :class:`~garment_ops.errors.ParameterError` naming the first field of
    ``s`` (a DrapeSettings) of the wrong type or out of its range."""
    from garment_ops.errors import ParameterError
    from garment_ops.limits import check_number, clip

    for f in dataclasses.fields(s):
        kind, low, high, low_open = SETTING_RANGES[f.name]
        v = getattr(s, f.name)
        what = f"drape setting {f.name}"
        if kind == "bool":
            if not isinstance(v, bool):
                raise ParameterError(f"{what} must be true or false, got {clip(v)}")
        elif kind == "float?" and v is None:
            continue
        else:
            check_number(v, what, low, high, low_open=low_open, integer=kind == "int")
    if s.min_frames > s.max_frames:
        raise ParameterError(f"drape setting min_frames ({s.min_frames}) must not exceed max_frames ({s.max_frames})")


def settings_with(overrides, base=None) -> "DrapeSettings":
    """``base`` (default DrapeSettings()) with ``overrides`` {field: value}: unknown
    names, wrong types and values out of range are a ParameterError."""
    from garment_ops.errors import ParameterError
    from garment_ops.limits import echo_names

    base = base or DrapeSettings()
    known = {f.name for f in dataclasses.fields(DrapeSettings)}
    bad = [k for k in overrides if k not in known]
    if bad:
        raise ParameterError(f"unknown drape setting(s) {echo_names(bad)}; known: {', '.join(sorted(known))}")
    return replace(base, **dict(overrides))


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
    from garment_ops.io import check_mesh

    v, f = check_mesh(v, f, "body")  # the one mesh rule: bounded coordinates, not degenerate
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

    @staticmethod
    def _springs(model, sewn, s: DrapeSettings, dt: float, x0: np.ndarray):
        """Warp arrays (pairs, rest, ke, kd) of the sewing springs, or None."""
        import warp as wp

        if len(sewn.spring_pairs) == 0:
            return None
        pairs = sewn.weld[sewn.spring_pairs]
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
        if len(pairs) == 0:
            return None
        mass = model.particle_mass.numpy().astype(np.float64)
        m = np.minimum(mass[pairs[:, 0]], mass[pairs[:, 1]])
        m = np.maximum(m, 1e-9)
        ke = s.sew_stiffness * m / dt**2
        kd = s.sew_damping * m / dt
        rest = np.linalg.norm(x0[pairs[:, 0]] - x0[pairs[:, 1]], axis=1)
        return (
            wp.array(pairs.astype(np.int32), dtype=int, device="cpu"),
            wp.array(rest.astype(np.float32), dtype=float, device="cpu"),
            wp.array(ke.astype(np.float32), dtype=float, device="cpu"),
            wp.array(kd.astype(np.float32), dtype=float, device="cpu"),
        )

    def _build(self, sewn, x0, cv, cf, material, s: DrapeSettings):
        """Model, solver, collision pipeline, contacts, two fresh states and the
        control of one phase."""
        import newton
        from newton.solvers import SolverStyle3D

        model = build_model(
            sewn, x0, cv, cf, style3d_stiffness(material),
            particle_radius=s.particle_radius_m, contact_ke=s.contact_ke, contact_kd=s.contact_kd,
            contact_mu=s.contact_mu,
        )
        with contextlib.redirect_stdout(io.StringIO()):  # "precompute() took ..."
            solver = SolverStyle3D(model, config=SolverStyle3D.Config(iterations=s.iterations, linear_iterations=s.linear_iterations))
        if not s.self_collision:
            solver.collision.stiff_vf = solver.collision.stiff_ee = solver.collision.stiff_ef = 0.0
        else:
            solver.collision = _BroadPhasePerFrame(solver.collision)
        pipe = newton.CollisionPipeline(model, soft_contact_gap=s.contact_gap_m)
        return model, solver, pipe, pipe.contacts(), [model.state(), model.state()], model.control()

    def _attempt(self, sample, body, s: DrapeSettings, verts, faces, cv, cf, sewn) -> DrapeResult:
        """One drape: place, (sew with springs, weld,) settle, measure."""
        import warp as wp

        from .kernels import hold_kernel, seam_spring_kernel

        t0 = time.perf_counter()
        c0 = time.process_time()  # the budget counts this process's CPU time, not the wall clock
        wall_stop = WALL_FACTOR * s.budget_s + WALL_SLACK_S
        tfaces = np.asarray(sample.mesh.faces, np.int32)
        uv = np.asarray(sample.mesh.uv, np.float32)
        tol = self.tolerances
        if s.equilibrium_frames == 0:  # no check asked for: nothing to gate
            tol = replace(tol, max_equilibrium_mean_m=None, max_equilibrium_p95_m=None)
        x0, layout_gap = place(sample, sewn, verts, gap=s.gap_m)
        x0 = push_outside(x0, cv, cf, s.placement_clearance_m)
        place_template = x0[sewn.weld]
        dt = 1.0 / (s.fps * s.substeps)
        seam_gaps: dict = {}

        def fail_build(exc):
            return DrapeResult(sample.garment_type, "failed", "build_error", None, tfaces, uv, Quality(),
                               seconds=time.perf_counter() - t0, settings=dataclasses.asdict(s), message=str(exc))

        try:
            model, solver, pipe, contacts, state, control = self._build(sewn, x0, cv, cf, sample.material, s)
        except (ValueError, RuntimeError, IndexError) as exc:
            return fail_build(exc)
        springs = self._springs(model, sewn, s, dt, x0)
        held = None  # (ids, positions): vertices put back after every step (soft phase)
        frames = 0
        exploded = timed_out = False
        seam_gap = 0.0

        def run(n_frames, stop):
            """Step up to n_frames frames; stop(frame, q, qd) -> True ends early."""
            nonlocal frames, exploded, timed_out
            s0, s1 = state
            for _ in range(n_frames):
                if isinstance(solver.collision, _BroadPhasePerFrame):
                    solver.collision.stale = True
                pipe.collide(s0, contacts)
                if springs is not None:
                    rest = np.maximum(0.0, springs_gap0 - s.sew_speed * frames / s.fps)
                    springs[1].assign(rest.astype(np.float32))
                for sub in range(s.substeps):
                    if sub and s.collide_every_step:
                        pipe.collide(s0, contacts)
                    s0.clear_forces()
                    if springs is not None:
                        wp.launch(seam_spring_kernel, dim=springs[0].shape[0],
                                  inputs=[s0.particle_q, s0.particle_qd, *springs], outputs=[s0.particle_f], device="cpu")
                    solver.step(s0, s1, control, contacts, dt)
                    s0, s1 = s1, s0
                    if held is not None:
                        wp.launch(hold_kernel, dim=held[0].shape[0], inputs=[held[0], held[1]],
                                  outputs=[s0.particle_q, s0.particle_qd], device="cpu")
                frames += 1
                q = s0.particle_q.numpy().astype(np.float64)
                if not np.all(np.isfinite(q)) or np.ptp(q, axis=0).max() > tol.explode_extent_m:
                    exploded = True
                    break
                if time.process_time() - c0 > s.budget_s or time.perf_counter() - t0 > wall_stop:
                    timed_out = True
                    break
                if stop(q, s0):
                    break
            state[0], state[1] = s0, s1

        # phase 1: seams that do not meet in the layout close on sewing springs
        if springs is not None:
            springs_gap0 = springs[1].numpy().astype(np.float64)
            pairs = springs[0].numpy()

            def closed(q, _s):
                return float(np.linalg.norm(q[pairs[:, 0]] - q[pairs[:, 1]], axis=1).max()) < s.sew_close_m

            run(s.sew_max_frames, closed)
            q = state[0].particle_q.numpy().astype(np.float64)
            gaps = np.linalg.norm(q[pairs[:, 0]] - q[pairs[:, 1]], axis=1)
            seam_gap = float(gaps.max()) if np.all(np.isfinite(gaps)) else float("inf")
            names = np.array(sewn.spring_stitch)
            keep = sewn.weld[sewn.spring_pairs[:, 0]] != sewn.weld[sewn.spring_pairs[:, 1]]
            names = names[keep]
            seam_gaps = {str(n): float(gaps[names == n].max()) for n in dict.fromkeys(names.tolist())}
            if not exploded and not timed_out:
                # weld them and go on from where the cloth is
                welded = weld_all(sewn)
                xw = np.zeros((welded.n_sim, 3))
                np.add.at(xw, welded.weld, q[sewn.weld])
                xw /= np.bincount(welded.weld, minlength=welded.n_sim)[:, None]
                try:
                    model, solver, pipe, contacts, state, control = self._build(welded, xw, cv, cf, sample.material, s)
                except (ValueError, RuntimeError, IndexError) as exc:
                    return fail_build(exc)
                sewn = welded
                springs = None

        def rebuild(material):
            """Go on from where the cloth is with ``material``: None, or the failed result."""
            nonlocal model, solver, pipe, contacts, state, control
            x = state[0].particle_q.numpy().astype(np.float64)
            try:
                model, solver, pipe, contacts, state, control = self._build(sewn, x, cv, cf, material, s)
            except (ValueError, RuntimeError, IndexError) as exc:
                return fail_build(exc)
            return None

        # phase 2: fall as soft cloth hanging from its supports (see DrapeSettings.drape_stretch, drape_strain)
        soft = None
        if s.drape_frames > 0 and not exploded and not timed_out:
            x_now = state[0].particle_q.numpy().astype(np.float64)
            pins = np.flatnonzero(support_vertices(sample, sewn))
            soft = _soft_material(sample.material, soft_stretch(s, x_now, pins))
        if soft is not None:
            failed = rebuild(soft)
            if failed is not None:
                return failed
            if len(pins):
                # held by putting them back after every step (zero-mass pins made
                # Style3D's self-collision explode where they touch other cloth)
                held = (wp.array(pins.astype(np.int32), dtype=int, device="cpu"),
                        wp.array(x_now[pins].astype(np.float32), dtype=wp.vec3, device="cpu"))
            run(s.drape_frames, lambda q, st: False)
            if not exploded and not timed_out:
                failed = rebuild(sample.material)
                if failed is not None:
                    return failed
                if held is not None and s.drape_hold_frames > 0:
                    run(s.drape_hold_frames, lambda q, st: False)
            held = None

        # phase 2b: relax, free, at an intermediate stiffness (see DrapeSettings.relax_stretch)
        relax = _soft_material(sample.material, s.relax_stretch)
        if relax is not None and s.relax_frames > 0 and not exploded and not timed_out:
            x_now = state[0].particle_q.numpy().astype(np.float64)
            failed = rebuild(relax)
            if failed is not None:
                return failed
            run(s.relax_frames, SettleRule(s, x_now))
            if not exploded and not timed_out:
                failed = rebuild(sample.material)
                if failed is not None:
                    return failed

        # phase 3: settle with the real material until static (low speed and the shape stopped changing)
        static = SettleRule(s, state[0].particle_q.numpy().astype(np.float64))
        if not exploded and not timed_out:
            run(s.max_frames, static)
        settled = static.settled
        q = state[0].particle_q.numpy().astype(np.float64)
        qd = state[0].particle_qd.numpy().astype(np.float64)
        trace = []
        t_check = time.perf_counter()
        if s.equilibrium_frames > 0 and not exploded and not timed_out:
            # the equilibrium check: the same model continued at a quarter of the time step
            sub = s.substeps * EQUILIBRIUM_STEP_DIVISOR
            h = dt / EQUILIBRIUM_STEP_DIVISOR
            s0, s1 = state
            for k in range(s.equilibrium_frames):
                s0, s1 = step_frame(solver, pipe, contacts, control, s0, s1, h, sub, s.collide_every_step)
                d = np.linalg.norm(s0.particle_q.numpy().astype(np.float64) - q, axis=1)
                if not np.all(np.isfinite(d)):
                    trace.append([(k + 1) / s.fps, float("inf"), float("inf"), float("inf")])
                    break
                trace.append([(k + 1) / s.fps, float(d.mean()), float(np.percentile(d, 95)), float(d.max())])
            state[0], state[1] = s0, s1
        check_s = time.perf_counter() - t_check
        motion = static.motion
        # placement positions in the final topology (for the anchor / sleeve figures)
        xp = np.zeros((sewn.n_sim, 3))
        np.add.at(xp, sewn.weld, place_template)
        xp /= np.bincount(sewn.weld, minlength=sewn.n_sim)[:, None]
        if exploded:
            qual = Quality(finite=bool(np.all(np.isfinite(q))), layout_seam_gap_m=layout_gap)
            qual.extent_m = float(np.nanmax(np.ptp(q, axis=0))) if np.any(np.isfinite(q)) else float("inf")
            reason = "exploded"
        else:
            qual = _quality.measure(sample, sewn, xp, q, qd, motion, verts, faces, layout_gap, tol)
            if trace:
                qual.equilibrium_s, qual.equilibrium_mean_m, qual.equilibrium_p95_m, qual.equilibrium_max_m = trace[-1]
                qual.equilibrium_trace = [t[:3] for t in trace]
            qual.seam_gap_m = max(qual.seam_gap_m, seam_gap)
            qual.seam_gaps_m = seam_gaps or qual.seam_gaps_m
            # out of budget in any phase: an unfinished state, whatever its figures say
            reason = "timeout" if timed_out else _quality.classify(qual, tol, settled)
        out = weld_output(sewn, q)[0].astype(np.float32)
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
            raw_verts=q[sewn.weld].astype(np.float32),
            check_seconds=check_s,
        )


class SettleRule:
    """The static rule of a settle phase, as a stop function called once per frame
    with (positions (n, 3) metres, state): static when, after ``min_frames``, the
    mean speed is below ``settle_mean_speed`` and no vertex moved more than
    ``settle_motion_m`` over the last ``settle_window`` frames. ``settled`` says
    whether it fired; ``motion`` is the largest displacement over the window so far."""

    def __init__(self, s: DrapeSettings, x_start: np.ndarray):
        self.s = s
        self.window = [x_start]
        self.frames = 0
        self.settled = False

    @property
    def motion(self) -> float:
        if len(self.window) < 2:
            return float("inf")
        return float(np.linalg.norm(self.window[-1] - self.window[0], axis=1).max())

    def __call__(self, q: np.ndarray, st) -> bool:
        s = self.s
        self.frames += 1
        self.window.append(q)
        if len(self.window) > s.settle_window + 1:
            self.window.pop(0)
        if self.frames >= s.min_frames and len(self.window) == s.settle_window + 1:
            if np.linalg.norm(st.particle_qd.numpy(), axis=1).mean() < s.settle_mean_speed and self.motion < s.settle_motion_m:
                self.settled = True
        return self.settled


def step_frame(solver, pipe, contacts, control, s0, s1, dt: float, substeps: int, collide_every_step: bool,
               after_step=None):
    """One frame of ``substeps`` solver steps of ``dt`` seconds from state ``s0``
    (body collision before the first or every step, the self-collision broad phase
    once); ``after_step(state)`` runs after each step. Returns the (current, spare) states."""
    if isinstance(solver.collision, _BroadPhasePerFrame):
        solver.collision.stale = True
    for j in range(substeps):
        if j == 0 or collide_every_step:
            pipe.collide(s0, contacts)
        s0.clear_forces()
        solver.step(s0, s1, control, contacts, dt)
        s0, s1 = s1, s0
        if after_step is not None:
            after_step(s0)
    return s0, s1


class _BroadPhasePerFrame:
    """Style3D's self-collision handler with its broad phase (BVH refit and
    candidate queries, ~45 % of a step on a 2.4k-vertex shirt) run once per
    frame instead of every solver step; narrow phase and forces still every
    iteration. ``SolverStyle3D.collision`` is the solver's documented
    replaceable handler; this delegates everything else to it."""

    def __init__(self, inner):
        self._inner = inner
        self.stale = True

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def frame_begin(self, particle_q, particle_qd, dt):
        if self.stale:
            self._inner.frame_begin(particle_q, particle_qd, dt)
            self.stale = False


def soft_stretch(s: DrapeSettings, x: np.ndarray, pins: np.ndarray, density: float | None = None) -> float | None:
    """Stretch stiffness of the soft drape phase, N/m: ``s.drape_stretch`` when
    set, else ``rho * g * L / s.drape_strain`` with ``rho`` the areal density
    ``density`` kg/m^2 (default the mapping's), ``L`` the largest distance,
    metres, of a vertex of ``x`` (n, 3, z up) from the nearest support ``pins``
    (indices; none: from the highest vertex). None when neither is set."""
    if s.drape_stretch is not None:
        return float(s.drape_stretch)
    if s.drape_strain is None:
        return None
    from scipy.spatial import cKDTree

    from .stiffness import DENSITY

    x = np.asarray(x, np.float64)
    anchors = x[pins] if len(pins) else x[[int(np.argmax(x[:, 2]))]]
    hang = float(cKDTree(anchors).query(x)[0].max())
    rho = DENSITY if density is None else float(density)
    return rho * 9.81 * max(hang, 0.01) / float(s.drape_strain)


def _soft_material(material, stretch: float | None):
    """The material of the soft drape phase: stretch (and shear, in the same
    proportion) lowered to ``stretch`` N/m; None when there is no such phase
    (``stretch`` None or not below the material's own)."""
    if stretch is None or float(material.stretch) <= stretch:
        return None
    f = stretch / float(material.stretch)
    return replace(material, stretch=float(stretch), shear=float(material.shear) * f)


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
