"""The pieces every drape phase shares (the :class:`~garment_ops.drape.draper.Draper`
loop and the Cusick test): Warp started quietly (:func:`quiet_warp`), one frame
of solver steps (:func:`step_frame`, with :class:`_BroadPhasePerFrame`), the
static rule that ends a settle phase (:class:`SettleRule`), the equilibrium check
(:func:`equilibrium_trace`) and the soft material of the soft drape phase
(:func:`soft_stretch`, :func:`_soft_material`).

Warp and Newton are imported by the callers (who own the solver and states);
this module imports only numpy at import time.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .settings import EQUILIBRIUM_STEP_DIVISOR, DrapeSettings


def quiet_warp() -> None:
    """Silence Warp's load/compile messages (``wp.config.quiet`` in older Warp,
    ``log_level`` in 1.19) and initialise it."""
    import warp as wp

    wp.config.quiet = True
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING
    wp.init()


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
               after_step=None, replay=None):
    """One frame of ``substeps`` solver steps of ``dt`` seconds from state ``s0``
    (body collision before the first or every step, the self-collision broad phase
    once); ``after_step(state)`` runs after each step (Warp work only when
    ``replay``, a :class:`~garment_ops.drape.replay.Replay` of this solver, records
    and replays the steps). Returns the (current, spare) states."""

    from .replay import frame_gate

    def one_step(s0, s1, first, _gate=None):
        if first and isinstance(solver.collision, _BroadPhasePerFrame):
            solver.collision.stale = True
        if first or collide_every_step:
            pipe.collide(s0, contacts)
        s0.clear_forces()
        solver.step(s0, s1, control, contacts, dt)
        s0, s1 = s1, s0
        if after_step is not None:
            after_step(s0)
        return s0, s1

    gate = frame_gate(solver, s0.particle_q)  # host-side decisions: before the (recorded) steps
    for j in range(substeps):
        s0, s1 = one_step(s0, s1, j == 0) if replay is None else replay.run(one_step, s0, s1, j == 0, gate)
    return s0, s1


def equilibrium_trace(solver, pipe, contacts, control, state: list, q: np.ndarray, s: DrapeSettings) -> list:
    """The equilibrium check: the end state ``state`` (the [current, spare] states,
    advanced in place) continued ``s.equilibrium_frames`` frames with the same
    model at ``1 / EQUILIBRIUM_STEP_DIVISOR`` of the time step (its steps
    replayed when ``s.replay``, :mod:`~garment_ops.drape.replay`). Returns one row
    per frame, [seconds, mean, p95, max displacement from ``q`` (n, 3) metres];
    a non-finite frame ends it with a row of inf."""
    from .replay import Replay

    sub = s.substeps * EQUILIBRIUM_STEP_DIVISOR
    h = 1.0 / (s.fps * s.substeps) / EQUILIBRIUM_STEP_DIVISOR
    trace = []
    s0, s1 = state
    replay = Replay(solver, enabled=s.replay)
    for k in range(s.equilibrium_frames):
        s0, s1 = step_frame(solver, pipe, contacts, control, s0, s1, h, sub, s.collide_every_step, replay=replay)
        d = np.linalg.norm(s0.particle_q.numpy().astype(np.float64) - q, axis=1)
        if not np.all(np.isfinite(d)):
            trace.append([(k + 1) / s.fps, float("inf"), float("inf"), float("inf")])
            break
        trace.append([(k + 1) / s.fps, float(d.mean()), float(np.percentile(d, 95)), float(d.max())])
    replay.close()
    state[0], state[1] = s0, s1
    return trace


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
