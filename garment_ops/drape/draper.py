"""The drape loop and the long-lived :class:`Draper`.

builder -> model -> states -> solver: :func:`~garment_ops.drape.builder.build_model`
builds a Newton model from the sewn, placed garment and the collision body; the
loop steps SolverStyle3D and swaps two states: first a soft drape phase (the
cloth falls with lowered stretch while its supports are held, see
:attr:`~garment_ops.drape.settings.DrapeSettings.drape_strain`), then the real
material until the cloth is static (low speed *and* a shape that stopped changing
over a window of frames, :class:`~garment_ops.drape.settle.SettleRule`), the time
budget runs out, or the frame limit is reached; the equilibrium check
(:func:`~garment_ops.drape.settle.equilibrium_trace`) continues the end state at a
quarter step. A failed attempt is retried once with a gentler setting (half the
time step, more iterations).

One :class:`Draper` per process (per core): Warp compiles and loads its kernels
on first use; a warm Draper drapes many samples in a row without paying that
again, and caches collision proxies and depth maps per body.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import time
from dataclasses import replace

import numpy as np

from garment_ops.errors import MeshError

from . import quality as _quality
from .builder import build_model, separate_coincident
from .collision import _body_arrays, _collision_mesh
from .contacts import BodyContacts
from .material_switch import set_material
from .placement import place, push_outside
from .sewing import sew, support_vertices, weld_all, weld_output
from .result import DrapeResult, Quality, Tolerances
from .settings import WALL_FACTOR, WALL_SLACK_S, DrapeSettings
from .settle import SettleRule, _BroadPhasePerFrame, _soft_material, equilibrium_trace, quiet_warp, soft_stretch
from .stiffness import style3d_stiffness
from .tangle import GatedUntangling


class Draper:
    """A long-lived simulator: compiles kernels once, drapes many samples."""

    def __init__(self, settings: DrapeSettings | None = None, tolerances: Tolerances | None = None):
        import warp as wp

        from .device import resolve_device

        quiet_warp()
        self.settings = settings or DrapeSettings()
        resolve_device(self.settings.device, "drape device")  # CUDA where there is none: one line, not Warp's traceback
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
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            prep = self._prepare(sample, body)
        except (MeshError, ValueError, IndexError, TypeError) as exc:
            return DrapeResult(
                sample.garment_type, "failed", "build_error", None, faces, uv, Quality(),
                seconds=time.perf_counter() - t0, cpu_seconds=time.process_time() - c0,
                compile_seconds=compile_s, attempts=0,
                settings=dataclasses.asdict(settings), message=str(exc),
            )
        history = []
        result = None
        for attempt, s in enumerate((settings, settings.gentler()) if retry else (settings,)):
            result = self._attempt(sample, body, s, *prep)
            history.append({"settings": dataclasses.asdict(s), "status": result.status, "reason": result.reason,
                            "frames": result.frames, "seconds": result.seconds, "cpu_seconds": result.cpu_seconds})
            if result.ok or result.reason == "build_error":
                break
        result.attempts = len(history)
        result.history = history
        result.seconds = time.perf_counter() - t0
        result.cpu_seconds = time.process_time() - c0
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
    def _spring_pairs(sewn):
        """(k, 2) simulation-vertex pairs of the sewing springs, or None when there are none."""
        if len(sewn.spring_pairs) == 0:
            return None
        pairs = sewn.weld[sewn.spring_pairs]
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
        return pairs if len(pairs) else None

    @staticmethod
    def _springs(model, sewn, s: DrapeSettings, dt: float, x0: np.ndarray):
        """Warp arrays (pairs, rest, ke, kd) of the sewing springs, or None."""
        import warp as wp

        pairs = Draper._spring_pairs(sewn)
        if pairs is None:
            return None
        mass = model.particle_mass.numpy().astype(np.float64)
        m = np.minimum(mass[pairs[:, 0]], mass[pairs[:, 1]])
        m = np.maximum(m, 1e-9)
        ke = s.sew_stiffness * m / dt**2
        kd = s.sew_damping * m / dt
        rest = np.linalg.norm(x0[pairs[:, 0]] - x0[pairs[:, 1]], axis=1)
        return (
            wp.array(pairs.astype(np.int32), dtype=int, device=s.device),
            wp.array(rest.astype(np.float32), dtype=float, device=s.device),
            wp.array(ke.astype(np.float32), dtype=float, device=s.device),
            wp.array(kd.astype(np.float32), dtype=float, device=s.device),
        )

    def _build(self, sewn, x0, cv, cf, material, s: DrapeSettings):
        """Model, solver, body contacts (:class:`~garment_ops.drape.contacts.BodyContacts`),
        their contacts, two fresh states and the control of one topology."""
        from newton.solvers import SolverStyle3D

        model = build_model(
            sewn, x0, cv, cf, style3d_stiffness(material),
            particle_radius=s.particle_radius_m, contact_ke=s.contact_ke, contact_kd=s.contact_kd,
            contact_mu=s.contact_mu, device=s.device,
        )
        with contextlib.redirect_stdout(io.StringIO()):  # "precompute() took ..."
            solver = SolverStyle3D(model, config=SolverStyle3D.Config(iterations=s.iterations, linear_iterations=s.linear_iterations))
        if not s.self_collision:
            solver.collision.stiff_vf = solver.collision.stiff_ee = solver.collision.stiff_ef = 0.0
        elif s.untangle_check_frames > 0:
            solver.collision = GatedUntangling(solver.collision, model, s.untangle_check_frames,
                                                s.untangle_release_tests)
        else:
            solver.collision = _BroadPhasePerFrame(solver.collision)
        pipe = BodyContacts(model, s.contact_gap_m)
        return model, solver, pipe, pipe.contacts(), [model.state(), model.state()], model.control()

    def _attempt(self, sample, body, s: DrapeSettings, verts, faces, cv, cf, sewn) -> DrapeResult:
        """One drape: place, (sew with springs, weld,) settle, measure."""
        import warp as wp

        from .kernels import hold_kernel, seam_spring_kernel
        from .replay import Replay, frame_gate

        t0 = time.perf_counter()
        c0 = time.process_time()  # the budget counts this process's CPU time, not the wall clock
        wall_stop = WALL_FACTOR * s.budget_s + WALL_SLACK_S
        tfaces = np.asarray(sample.mesh.faces, np.int32)
        uv = np.asarray(sample.mesh.uv, np.float32)
        tol = self.tolerances
        if s.equilibrium_frames == 0:  # no check asked for: nothing to gate
            tol = replace(tol, max_equilibrium_mean_m=None, max_equilibrium_p95_m=None)
        x0, layout_gap = place(sample, sewn, verts, gap=s.gap_m)
        x0 = push_outside(x0, cv, cf, s.placement_clearance_m, device=s.device)
        place_template = x0[sewn.weld]
        dt = 1.0 / (s.fps * s.substeps)
        seam_gaps: dict = {}

        def fail_build(exc):
            return DrapeResult(sample.garment_type, "failed", "build_error", None, tfaces, uv, Quality(),
                               seconds=time.perf_counter() - t0, cpu_seconds=time.process_time() - c0,
                               settings=dataclasses.asdict(s), message=str(exc))

        def build(mesh, x, material):
            """A new model of ``mesh`` at ``x`` with ``material``: None, or the failed result."""
            nonlocal model, solver, pipe, contacts, state, control
            try:
                model, solver, pipe, contacts, state, control = self._build(mesh, x, cv, cf, material, s)
            except (ValueError, RuntimeError, IndexError) as exc:
                return fail_build(exc)
            return None

        # a model is built when a phase first needs one (once per topology: the
        # phases change its material in place); until then the cloth is at ``pending``
        model = solver = pipe = contacts = state = control = None
        pending = x0
        springs = None
        if self._spring_pairs(sewn) is not None:
            failed = build(sewn, x0, sample.material)
            if failed is not None:
                return failed
            springs = self._springs(model, sewn, s, dt, x0)

        def positions():
            """Where the cloth is now, (n, 3) metres (as a model built there would hold it)."""
            if model is None:
                return separate_coincident(sewn, pending).astype(np.float32).astype(np.float64)
            return state[0].particle_q.numpy().astype(np.float64)
        held = None  # (ids, positions): vertices put back after every step (soft phase)
        frames = 0
        exploded = timed_out = False
        seam_gap = 0.0

        def one_step(s0, s1, first, _gate=None):
            """One solver step's Warp work (replay.py records and replays it: no host reads here)."""
            if first and isinstance(solver.collision, _BroadPhasePerFrame):
                solver.collision.stale = True
            if first or s.collide_every_step:
                pipe.collide(s0, contacts)
            s0.clear_forces()
            if springs is not None:
                wp.launch(seam_spring_kernel, dim=springs[0].shape[0],
                          inputs=[s0.particle_q, s0.particle_qd, *springs], outputs=[s0.particle_f], device=s.device)
            solver.step(s0, s1, control, contacts, dt)
            s0, s1 = s1, s0
            if held is not None:
                wp.launch(hold_kernel, dim=held[0].shape[0], inputs=[held[0], held[1]],
                          outputs=[s0.particle_q, s0.particle_qd], device=s.device)
            return s0, s1

        def run(n_frames, stop):
            """Step up to n_frames frames; stop(frame, q, qd) -> True ends early."""
            nonlocal frames, exploded, timed_out
            s0, s1 = state
            replay = Replay(solver, enabled=s.replay)
            for _ in range(n_frames):
                if springs is not None:  # the springs' rest lengths: a persistent buffer, updated in place
                    rest = np.maximum(0.0, springs_gap0 - s.sew_speed * frames / s.fps)
                    springs[1].assign(rest.astype(np.float32))
                gate = frame_gate(solver, s0.particle_q)  # host-side decisions: before the recorded steps
                for sub in range(s.substeps):
                    s0, s1 = replay.run(one_step, s0, s1, sub == 0, gate)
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
            replay.close()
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
                sewn = welded  # a new topology: built by the next phase
                model, pending = None, xw
                springs = None

        def rebuild(material):
            """Go on from where the cloth is, at rest, with ``material`` (in place,
            :func:`~garment_ops.drape.material_switch.set_material`): None, or the failed result."""
            if model is None:
                return build(sewn, positions(), material)
            try:
                set_material(model, solver, style3d_stiffness(material), state)
            except (ValueError, RuntimeError, IndexError) as exc:
                return fail_build(exc)
            return None

        # phase 2: fall as soft cloth hanging from its supports (see DrapeSettings.drape_stretch, drape_strain)
        soft = None
        if s.drape_frames > 0 and not exploded and not timed_out:
            x_now = positions()
            pins = np.flatnonzero(support_vertices(sample, sewn))
            soft = _soft_material(sample.material, soft_stretch(s, x_now, pins))
        if soft is not None:
            failed = rebuild(soft)
            if failed is not None:
                return failed
            if len(pins):
                # held by putting them back after every step (zero-mass pins made
                # Style3D's self-collision explode where they touch other cloth)
                held = (wp.array(pins.astype(np.int32), dtype=int, device=s.device),
                        wp.array(x_now[pins].astype(np.float32), dtype=wp.vec3, device=s.device))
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
            x_now = positions()
            failed = rebuild(relax)
            if failed is not None:
                return failed
            run(s.relax_frames, SettleRule(s, x_now))
            if not exploded and not timed_out:
                failed = rebuild(sample.material)
                if failed is not None:
                    return failed

        # phase 3: settle with the real material until static (low speed and the shape stopped changing)
        if model is None:
            failed = rebuild(sample.material)
            if failed is not None:
                return failed
        static = SettleRule(s, state[0].particle_q.numpy().astype(np.float64))
        if not exploded and not timed_out:
            run(s.max_frames, static)
        settled = static.settled
        q = state[0].particle_q.numpy().astype(np.float64)
        qd = state[0].particle_qd.numpy().astype(np.float64)
        trace = []
        t_check = time.perf_counter()
        if s.equilibrium_frames > 0 and not exploded and not timed_out:
            if isinstance(solver.collision, GatedUntangling):
                solver.collision.restart()
            trace = equilibrium_trace(solver, pipe, contacts, control, state, q, s)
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
            qual = _quality.measure(sample, sewn, xp, q, qd, motion, verts, faces, layout_gap, tol, device=s.device)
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
            cpu_seconds=time.process_time() - c0,
            settings=dataclasses.asdict(s),
            raw_verts=q[sewn.weld].astype(np.float32),
            check_seconds=check_s,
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
