"""The Cusick drape test (BS 5058 / ISO 9073-9) run with the project's drape recipe.

A circular specimen (30 cm) lies centred on a support disk (18 cm); the part on
the disk is clamped and the rest hangs and falls into folds. The drape
coefficient is ``DC = (shadow - disk) / (specimen - disk)`` (the shadow is the
specimen's vertical projection): near 100 % the cloth stands out like a board,
near 0 % it hangs straight down. Real fabrics (NOTES.md): chiffon and georgette
~20-30 %, ordinary woven dress fabrics 35-60 %, stiff organdy above 80 %, 4-8
folds.

The specimen is simulated with the same pieces and phases as a garment
(:mod:`garment_ops.drape.draper`): Style3D with the project's material mapping
(:func:`~garment_ops.drape.stiffness.style3d_stiffness`), the soft drape phase
at the recipe's soft stiffness (:func:`~garment_ops.drape.settle.soft_stretch`: the
fixed ``drape_stretch``, or the ``drape_strain`` rule, ~4.4 N/m for the 6 cm overhang
at 2 %) for ``drape_frames`` frames, then the real
material until the static rule, then the equilibrium check. The disk
region is held throughout (the clamp), the disk itself is a collision body.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass, field

import numpy as np

SPECIMEN_RADIUS_M = 0.15
DISK_RADIUS_M = 0.09


@dataclass
class CusickResult:
    """One Cusick test. Areas in m^2, lengths in metres."""

    drape_coefficient: float
    """(shadow - disk) / (specimen - disk), 0..1."""
    folds: int
    """Lobes of the hanging hem (outward swings of its radius by angle)."""
    shadow_area_m2: float
    frames: int
    settled: bool
    seconds: float
    equilibrium_mean_m: float = float("nan")
    equilibrium_p95_m: float = float("nan")
    hem_radius_m: np.ndarray = field(default=None, repr=False)
    """(bins,) outermost projected hem radius by angle."""
    verts: np.ndarray = field(default=None, repr=False)
    """(n, 3) end state, metres."""
    faces: np.ndarray = field(default=None, repr=False)


def specimen_mesh(edge_m: float = 0.006, radius_m: float = SPECIMEN_RADIUS_M) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A disk of concentric rings ``edge_m`` apart (ring k has ~6k vertices).

    Returns (xy (n, 2) metres, faces (m, 3) int32 counter-clockwise, ring index (n,) int)."""
    rings = max(2, int(round(radius_m / edge_m)))
    pts = [np.zeros((1, 2))]
    ring_of = [np.zeros(1, int)]
    angles = [np.zeros(1)]
    for k in range(1, rings + 1):
        n = 6 * k
        a = (np.arange(n) + 0.5 * (k % 2)) * 2 * np.pi / n
        r = radius_m * k / rings
        pts.append(np.stack([r * np.cos(a), r * np.sin(a)], 1))
        ring_of.append(np.full(n, k))
        angles.append(a)
    faces = []
    start = np.cumsum([0] + [len(p) for p in pts])
    for k in range(1, rings + 1):
        inner = np.arange(start[k - 1], start[k])
        outer = np.arange(start[k], start[k + 1])
        if k == 1:
            faces += [[0, outer[j], outer[(j + 1) % len(outer)]] for j in range(len(outer))]
            continue
        ai, ao = angles[k - 1], angles[k]
        ni, no = len(inner), len(outer)
        i = j = 0  # zip the two rings by angle: advance the ring whose next vertex comes first
        while i < ni or j < no:
            next_i = ai[(i + 1) % ni] + 2 * np.pi * ((i + 1) // ni)
            next_o = ao[(j + 1) % no] + 2 * np.pi * ((j + 1) // no)
            if j < no and (i >= ni or next_o <= next_i):
                faces.append([inner[i % ni], outer[j], outer[(j + 1) % no]])
                j += 1
            else:
                faces.append([inner[i], outer[j % no], inner[(i + 1) % ni]])
                i += 1
    xy = np.concatenate(pts)
    f = np.asarray(faces, np.int64)
    # counter-clockwise seen from +z
    e1, e2 = xy[f[:, 1]] - xy[f[:, 0]], xy[f[:, 2]] - xy[f[:, 0]]
    cw = (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) < 0
    f[cw] = f[cw][:, [0, 2, 1]]
    return xy, f.astype(np.int32), np.concatenate(ring_of)


def shadow_area(verts: np.ndarray, faces: np.ndarray, pixel_m: float = 0.0005) -> float:
    """Area, m^2, of the union of the triangles projected on the xy plane (rasterised)."""
    from PIL import Image, ImageDraw

    lo = verts[:, :2].min(axis=0) - 2 * pixel_m
    size = np.ceil((verts[:, :2].max(axis=0) + 2 * pixel_m - lo) / pixel_m).astype(int)
    img = Image.new("1", (int(size[0]), int(size[1])), 0)
    draw = ImageDraw.Draw(img)
    p = (verts[:, :2] - lo) / pixel_m
    for tri in p[faces]:
        draw.polygon([tuple(v) for v in tri], fill=1)
    return float(np.count_nonzero(np.asarray(img))) * pixel_m**2


def hem_radius(verts: np.ndarray, hem: np.ndarray, rest_angle: np.ndarray, bins: int = 180) -> np.ndarray:
    """(bins,) outermost projected radius of the hem vertices by their rest angle."""
    r = np.linalg.norm(verts[hem, :2], axis=1)
    k = np.minimum(((rest_angle % (2 * np.pi)) / (2 * np.pi) * bins).astype(int), bins - 1)
    prof = np.full(bins, np.nan)
    np.fmax.at(prof, k, r)
    ok = np.isfinite(prof)
    idx = np.arange(bins)
    return np.interp(idx, idx[ok], prof[ok], period=bins)


def count_folds(profile: np.ndarray, smooth: int = 5, hysteresis_m: float = 0.003) -> int:
    """Outward swings of a closed radius profile about its mean: upward crossings
    of +hysteresis after having been below -hysteresis (a lightly smoothed profile)."""
    pad = smooth // 2
    p = np.convolve(np.r_[profile[-pad:], profile, profile[:pad]], np.ones(smooth) / smooth, "valid")
    dev = p - p.mean()
    if np.ptp(dev) < 2 * hysteresis_m:
        return 0
    start = int(np.argmin(dev))  # begin in a trough
    state, n = -1, 0
    for v in np.roll(dev, -start):
        if state < 0 and v > hysteresis_m:
            state, n = 1, n + 1
        elif state > 0 and v < -hysteresis_m:
            state = -1
    return n


def cusick_test(material, settings=None, *, edge_m: float = 0.006, density: float | None = None) -> CusickResult:
    """Drape a 30 cm specimen of ``material`` on an 18 cm disk with the recipe in
    ``settings`` (a DrapeSettings; default the project's) and measure it.

    ``edge_m``: ring spacing of the specimen mesh (folds are resolved when the
    bending length (B/(rho g))^(1/3) is above about two edges); ``density``
    kg/m^2 overrides the mapping's areal density."""
    import time

    import newton
    import trimesh
    import warp as wp
    from newton.solvers import SolverStyle3D

    from .builder import build_model
    from .settings import EQUILIBRIUM_STEP_DIVISOR, DrapeSettings
    from .settle import SettleRule, _BroadPhasePerFrame, _soft_material, quiet_warp, soft_stretch, step_frame
    from .kernels import hold_kernel
    from .sewing import SewnMesh
    from .stiffness import style3d_stiffness

    quiet_warp()
    s = settings or DrapeSettings()
    t0 = time.perf_counter()
    xy, faces, ring = specimen_mesh(edge_m)
    n = len(xy)
    ident = np.arange(n)
    sewn = SewnMesh(weld=ident, rep=ident, faces=faces, rest_m=xy, pattern_rest_m=xy, template_faces=faces,
                    side=np.zeros(n, np.int8), seam_pairs=np.zeros((0, 2), int), spring_pairs=np.zeros((0, 2), int),
                    out_weld=ident)
    disk = trimesh.creation.cylinder(radius=DISK_RADIUS_M, height=0.02, sections=96)
    disk.apply_translation((0.0, 0.0, -0.01))
    z0 = s.particle_radius_m + 0.002
    x0 = np.c_[xy, np.full(n, z0)]
    r_rest = np.linalg.norm(xy, axis=1)
    clamp = np.flatnonzero(r_rest <= DISK_RADIUS_M + 1e-9)
    hem = np.flatnonzero(ring == ring.max())
    hem_angle = np.arctan2(xy[hem, 1], xy[hem, 0])
    dt = 1.0 / (s.fps * s.substeps)

    def build(x, material):
        stiff = style3d_stiffness(material)
        if density is not None:
            stiff = type(stiff)(stiff.tri_aniso_ke, stiff.edge_aniso_ke, float(density))
        model = build_model(sewn, x, np.asarray(disk.vertices), np.asarray(disk.faces), stiff,
                            particle_radius=s.particle_radius_m, contact_ke=s.contact_ke, contact_kd=s.contact_kd,
                            contact_mu=s.contact_mu, device=s.device)
        with contextlib.redirect_stdout(io.StringIO()):
            solver = SolverStyle3D(model, config=SolverStyle3D.Config(iterations=s.iterations,
                                                                      linear_iterations=s.linear_iterations))
        if s.self_collision:
            solver.collision = _BroadPhasePerFrame(solver.collision)
        else:
            solver.collision.stiff_vf = solver.collision.stiff_ee = solver.collision.stiff_ef = 0.0
        pipe = newton.CollisionPipeline(model, soft_contact_gap=s.contact_gap_m)
        return model, solver, pipe, pipe.contacts(), [model.state(), model.state()], model.control()

    held = (wp.array(clamp.astype(np.int32), dtype=int, device=s.device),
            wp.array(x0[clamp].astype(np.float32), dtype=wp.vec3, device=s.device))
    frames = 0

    def clamp_back(st):
        wp.launch(hold_kernel, dim=len(clamp), inputs=[held[0], held[1]],
                  outputs=[st.particle_q, st.particle_qd], device=s.device)

    def run(sim, n_frames, h, sub, stop=None):
        nonlocal frames
        model, solver, pipe, contacts, state, control = sim
        s0, s1 = state
        for _ in range(n_frames):
            s0, s1 = step_frame(solver, pipe, contacts, control, s0, s1, h, sub, s.collide_every_step, clamp_back)
            frames += 1
            q = s0.particle_q.numpy().astype(np.float64)
            if not np.all(np.isfinite(q)):
                break
            if stop is not None and stop(q, s0):
                break
        state[0], state[1] = s0, s1
        return state[0].particle_q.numpy().astype(np.float64)

    x = x0
    soft = _soft_material(material, soft_stretch(s, x0, clamp, density))
    if soft is not None and s.drape_frames > 0:
        x = run(build(x, soft), s.drape_frames, dt, s.substeps)
    relax = _soft_material(material, s.relax_stretch)
    if relax is not None and s.relax_frames > 0:
        x = run(build(x, relax), s.relax_frames, dt, s.substeps, SettleRule(s, x))
    sim = build(x, material)
    rule = SettleRule(s, x)
    x = run(sim, s.max_frames, dt, s.substeps, rule)
    settled = rule.settled
    eq_mean = eq_p95 = float("nan")
    if s.equilibrium_frames > 0 and np.all(np.isfinite(x)):
        xe = run(sim, s.equilibrium_frames, dt / EQUILIBRIUM_STEP_DIVISOR, s.substeps * EQUILIBRIUM_STEP_DIVISOR)
        d = np.linalg.norm(xe - x, axis=1)
        eq_mean, eq_p95 = float(d.mean()), float(np.percentile(d, 95))
    if not np.all(np.isfinite(x)):
        return CusickResult(float("nan"), 0, float("nan"), frames, False, time.perf_counter() - t0, verts=x, faces=faces)
    spec_area = shadow_area(x0, faces)  # the flat specimen through the same rasteriser
    disk_area = np.pi * DISK_RADIUS_M**2
    shadow = shadow_area(x, faces)
    prof = hem_radius(x, hem, hem_angle)
    return CusickResult(
        drape_coefficient=(shadow - disk_area) / (spec_area - disk_area), folds=count_folds(prof),
        shadow_area_m2=shadow, frames=frames, settled=settled, seconds=time.perf_counter() - t0,
        equilibrium_mean_m=eq_mean, equilibrium_p95_m=eq_p95, hem_radius_m=prof, verts=x, faces=faces,
    )
