"""Collision work only where needed (issue 20): the body contacts of our own
kernel equal Newton's pipeline's, edge-face untangling gated on a tangle test
still untangles cloth that starts crossed, a material changed in place steps
like a rebuilt model, and a gated drape ends where an ungated one does."""

from __future__ import annotations

import contextlib
import io
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("newton")
pytest.importorskip("warp")

from garment_ops.body import make_body, measure  # noqa: E402
from garment_ops.drape import Draper, DrapeSettings  # noqa: E402
from garment_ops.drape.contacts import BodyContacts  # noqa: E402
from garment_ops.drape.material_switch import set_material  # noqa: E402
from garment_ops.drape.placement import place, push_outside  # noqa: E402
from garment_ops.drape.settle import _soft_material, quiet_warp, step_frame  # noqa: E402
from garment_ops.drape.stiffness import style3d_stiffness  # noqa: E402
from garment_ops.drape.tangle import GatedUntangling, count_crossings  # noqa: E402
from garment_ops.patterns import make_sample  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    """A coarse skirt placed on the mean body, and a warm Draper."""
    body = make_body(None)
    sample = make_sample("skirt", measurements=measure(body), resolution="coarse")
    draper = Draper()
    verts, faces, cv, cf, sewn = draper._prepare(sample, body)
    x0, _ = place(sample, sewn, verts, gap=draper.settings.gap_m)
    x0 = push_outside(x0, cv, cf, draper.settings.placement_clearance_m)
    return draper, sample, body, sewn, x0, cv, cf


def _sorted_contacts(contacts):
    n = int(contacts.soft_contact_count.numpy()[0])
    p = contacts.soft_contact_particle.numpy()[:n]
    order = np.argsort(p)
    return (p[order], contacts.soft_contact_body_pos.numpy()[:n][order],
            contacts.soft_contact_normal.numpy()[:n][order])


def test_body_contacts_equal_the_pipelines(scene):
    import newton

    draper, sample, _, sewn, x0, cv, cf = scene
    s = draper.settings
    model, *_ = draper._build(sewn, x0, cv, cf, sample.material, s)
    pipe = newton.CollisionPipeline(model, soft_contact_gap=s.contact_gap_m)
    ours = BodyContacts(model, s.contact_gap_m)
    a, b = pipe.contacts(), ours.contacts()
    state = model.state()
    rng = np.random.default_rng(0)
    seen = 0
    for k in range(3):  # as placed, and pushed 1-2 cm towards and into the body
        q = x0 + rng.normal(0.0, 0.01 * k, x0.shape)
        state.particle_q.assign(q.astype(np.float32))
        pipe.collide(state, a)
        ours.collide(state, b)
        ca, cb = _sorted_contacts(a), _sorted_contacts(b)
        seen += len(ca[0])
        for u, v in zip(ca, cb):
            np.testing.assert_array_equal(u, v)
    assert seen > 50  # the skirt's waist touches the body


def _crossed_sheets():
    """A 20 cm sheet and an 8 cm sheet tilted 45 degrees through it, no gravity."""
    import newton
    import warp as wp
    from newton.solvers import SolverStyle3D, style3d

    b = newton.ModelBuilder(up_axis=newton.Axis.Z, gravity=(0.0, 0.0, 0.0))
    SolverStyle3D.register_custom_attributes(b)
    kw = dict(vel=wp.vec3(0.0), mass=0.001, tri_aniso_ke=wp.vec3(1e2, 1e2, 1e1), edge_aniso_ke=wp.vec3(1e-5, 1e-5, 1e-5))
    style3d.add_cloth_grid(b, pos=wp.vec3(-0.1, -0.1, 0.5), rot=wp.quat_identity(), dim_x=16, dim_y=16,
                           cell_x=0.0125, cell_y=0.0125, **kw)
    tilt = wp.quat_from_axis_angle(wp.vec3(1.0, 0.0, 0.0), float(np.radians(45.0)))
    style3d.add_cloth_grid(b, pos=wp.vec3(-0.04, -0.04, 0.48), rot=tilt, dim_x=8, dim_y=8,
                           cell_x=0.01, cell_y=0.01, **kw)
    return b.finalize(device="cpu")


def _run_sheets(untangle: bool, frames: int = 12, release: int = 0):
    import newton
    from newton.solvers import SolverStyle3D

    model = _crossed_sheets()
    with contextlib.redirect_stdout(io.StringIO()):
        solver = SolverStyle3D(model, config=SolverStyle3D.Config(iterations=3, linear_iterations=5))
    if not untangle:
        solver.collision.stiff_ef = 0.0  # what the gate turns on: off for good
    gate = solver.collision = GatedUntangling(solver.collision, model, 4, release)
    s0, s1 = model.state(), model.state()
    contacts = newton.Contacts(0, 0, device="cpu")  # no body: nothing to collide with

    class NoBody:
        def collide(self, state, contacts):
            pass

    for _ in range(frames):
        s0, s1 = step_frame(solver, NoBody(), contacts, model.control(), s0, s1, 1.0 / 300.0, 5, False)
    return model, gate, count_crossings(model, s0.particle_q)


def test_tangled_start_is_untangled():
    quiet_warp()
    model = _crossed_sheets()
    start = count_crossings(model, model.particle_q)
    assert start > 10
    _, gate, end = _run_sheets(untangle=True)
    assert gate.latched and gate.frames_untangling == gate.frames  # on from the first crossing found
    assert end == 0
    _, gate_off, end_off = _run_sheets(untangle=False)
    assert end_off > 10  # without untangling the sheets stay crossed: it is the untangling that untangles


def test_untangling_stops_after_clean_tests_once():
    """With release 2 the gate switches untangling off after two clean tests in a row, and the
    sheets it untangled stay apart."""
    quiet_warp()
    _, gate, end = _run_sheets(untangle=True, frames=24, release=2)
    assert gate.released and not gate.on and not gate.latched
    assert 0 < gate.frames_untangling < gate.frames
    assert end == 0


def test_material_in_place_steps_like_a_rebuilt_model(scene):
    draper, sample, _, sewn, x0, cv, cf = scene
    s = draper.settings
    dt = 1.0 / (s.fps * s.substeps)
    soft = _soft_material(sample.material, 0.2 * float(sample.material.stretch))
    model, solver, pipe, contacts, state, control = draper._build(sewn, x0, cv, cf, sample.material, s)

    def frames(solver, pipe, contacts, control, state, n):
        s0, s1 = state
        for _ in range(n):
            s0, s1 = step_frame(solver, pipe, contacts, control, s0, s1, dt, s.substeps, s.collide_every_step)
        state[0], state[1] = s0, s1
        return s0.particle_q.numpy()

    x = frames(solver, pipe, contacts, control, state, 4).astype(np.float64)
    fresh = draper._build(sewn, x, cv, cf, soft, s)
    set_material(model, solver, style3d_stiffness(soft), state)
    np.testing.assert_array_equal(model.style3d.tri_aniso_ke.numpy(), fresh[0].style3d.tri_aniso_ke.numpy())
    np.testing.assert_array_equal(solver.pd_diags.numpy(), fresh[1].pd_diags.numpy())
    a = frames(solver, pipe, contacts, control, state, 4)
    _, f_solver, f_pipe, f_contacts, f_state, f_control = fresh
    b = frames(f_solver, f_pipe, f_contacts, f_control, f_state, 4)
    assert np.abs(a - b).max() < 1e-6  # metres
    assert np.abs(a - x).max() > 1e-3  # it moved: the comparison is not of two resting states


def test_gated_drape_ends_where_an_ungated_one_does(scene):
    draper, sample, body, *_ = scene
    gated = draper.drape(sample, body)
    ungated = draper.drape(sample, body, settings=replace(DrapeSettings(), untangle_check_frames=0))
    assert gated.ok and ungated.ok
    assert gated.frames == ungated.frames
    assert np.abs(gated.verts - ungated.verts).max() < 1e-3  # metres
    qa, qb = gated.quality, ungated.quality
    for k in ("strain_p99", "strain_max", "seam_gap_m", "max_penetration_m", "inside_fraction"):
        assert abs(getattr(qa, k) - getattr(qb, k)) <= 1e-3 + 0.01 * abs(getattr(qb, k)), k
    for k in ("equilibrium_mean_m", "equilibrium_p95_m"):
        assert abs(getattr(qa, k) - getattr(qb, k)) < 2e-4, k  # 0.2 mm against the 5 / 15 mm gate


def test_a_shirt_whose_untangling_switches_settles(scene, monkeypatch):
    """small.yaml's shirt #2 comes apart and crosses again while it falls: with untangling
    switched off the moment a test counted no crossing, it never settled (not_static after
    300 frames; ungated it settles in 106). Untangling now stops only after
    ``untangle_release_tests`` clean tests in a row, once per model; this shirt's welded
    model releases it, and the drape settles."""
    from garment_ops.dataset.config import load_config
    from garment_ops.dataset.pipeline import drape_settings
    from garment_ops.dataset.specs import make_spec
    from garment_ops.drape import tangle

    gates = []
    init = tangle.GatedUntangling.__init__

    def spy(self, *a, **k):
        init(self, *a, **k)
        gates.append(self)

    monkeypatch.setattr(tangle.GatedUntangling, "__init__", spy)
    draper = scene[0]
    cfg = load_config(Path(__file__).resolve().parents[1] / "configs" / "small.yaml")
    spec = make_spec(cfg, "shirt", 2)
    r = draper.drape(spec.sample, spec.body, settings=drape_settings(cfg), retry=False)
    assert r.ok, (r.reason, r.frames)
    assert any(g.released for g in gates), [(g.tests, g.frames, g.frames_untangling) for g in gates]
    assert r.quality.equilibrium_p95_m < 0.015 and r.quality.equilibrium_mean_m < 0.005
