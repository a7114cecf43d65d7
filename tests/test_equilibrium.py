"""Is a drape an equilibrium of its own material, and does the material range drape
like fabrics? The equilibrium check every drape carries, and the Cusick drape test.

Coarse meshes and a warm Draper keep this file to about a minute; the full-size
figures come from benchmarks/bench_equilibrium.py and benchmarks/bench_cusick.py.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("newton")
pytest.importorskip("warp")

from garment_ops.body import make_body, measure  # noqa: E402
from garment_ops.drape import Draper, Tolerances  # noqa: E402
from garment_ops.drape.settings import DrapeSettings  # noqa: E402
from garment_ops.drape.quality import classify  # noqa: E402
from garment_ops.patterns import make_sample  # noqa: E402
from garment_ops.patterns.material import Material  # noqa: E402


FIDELITY = DrapeSettings(drape_stretch=None, drape_strain=0.02, drape_frames=60, settle_mean_speed=0.005,
                         settle_motion_m=0.002, max_frames=240)
"""The recipe issue 12 measured to meet its targets (README, drape fidelity): the default."""


def test_the_default_recipe_is_the_measured_one():
    assert DrapeSettings() == FIDELITY
    tol = Tolerances()
    assert (tol.max_equilibrium_mean_m, tol.max_equilibrium_p95_m) == (0.005, 0.015)


@pytest.fixture(scope="module")
def draper():
    return Draper()


@pytest.fixture(scope="module")
def body():
    return make_body(None)


_cache: dict = {}


def _drape(draper, body, garment_type, **settings):
    key = (garment_type, tuple(sorted(settings.items())))
    if key not in _cache:
        sample = make_sample(garment_type, measurements=measure(body), resolution="coarse")
        s = replace(draper.settings, **settings)
        _cache[key] = draper.drape(sample, body, settings=s, retry=False)
    return _cache[key]


@pytest.mark.parametrize("garment_type", ["skirt", "shirt", "kimono"])
def test_every_drape_reports_its_equilibrium_check(draper, body, garment_type):
    r = _drape(draper, body, garment_type)
    assert r.ok, (r.reason, r.quality)
    q = r.quality
    frames = DrapeSettings().equilibrium_frames
    assert frames > 0
    assert q.equilibrium_s == pytest.approx(frames / DrapeSettings().fps)
    assert len(q.equilibrium_trace) == frames
    times = [t for t, _, _ in q.equilibrium_trace]
    assert times == sorted(times) and times[-1] == pytest.approx(q.equilibrium_s)
    # a real continuation: it moves the cloth a little, and less than issue 12's 5 / 15 mm
    assert 0.0 < q.equilibrium_mean_m <= q.equilibrium_p95_m <= q.equilibrium_max_m, q
    assert q.equilibrium_mean_m < 0.005 and q.equilibrium_p95_m < 0.015, q
    assert r.check_seconds > 0.0
    rep = r.report()
    assert rep["quality"]["equilibrium_mean_m"] == q.equilibrium_mean_m
    assert rep["check_seconds"] == r.check_seconds


def test_the_check_leaves_the_drape_as_it_was(draper, body):
    """The check continues a copy of the end state: the drape returned is the same
    with and without it (and without it the figures say 'not measured')."""
    with_check = _drape(draper, body, "skirt")
    without = _drape(draper, body, "skirt", equilibrium_frames=0)
    assert np.array_equal(with_check.verts, without.verts)
    assert math.isnan(without.quality.equilibrium_mean_m) and without.quality.equilibrium_trace == []


def test_the_gate_fails_a_drape_that_still_moves(draper, body):
    r = _drape(draper, body, "skirt")
    q = r.quality
    assert classify(q, Tolerances(), True) is None  # gated by default, and this one is static
    assert classify(q, Tolerances(max_equilibrium_mean_m=None, max_equilibrium_p95_m=None), True) is None
    tight = Tolerances(max_equilibrium_mean_m=q.equilibrium_mean_m / 2)
    assert classify(q, tight, True) == "not_static"
    assert classify(q, Tolerances(max_equilibrium_p95_m=q.equilibrium_p95_m / 2), True) == "not_static"
    assert classify(q, Tolerances(max_equilibrium_mean_m=2 * q.equilibrium_mean_m,
                                  max_equilibrium_p95_m=2 * q.equilibrium_p95_m), True) is None
    unchecked = _drape(draper, body, "skirt", equilibrium_frames=0)
    assert unchecked.ok, "a drape with the check turned off is not gated on it"
    assert classify(unchecked.quality, tight, True) == "not_static", "a gate asked for needs the check"


# ---------------------------------------------------------------- the Cusick drape test


def test_cusick_measures_flat_and_folded_shapes():
    from garment_ops.drape.cusick import count_folds, shadow_area, specimen_mesh

    xy, faces, ring = specimen_mesh(0.01)
    flat = np.c_[xy, np.zeros(len(xy))]
    assert shadow_area(flat, faces) == pytest.approx(np.pi * 0.15**2, rel=0.01)
    # the same cloth folded down outside 9 cm: its shadow is the disk
    r = np.linalg.norm(xy, axis=1)
    hang = flat.copy()
    out = r > 0.09
    hang[out, :2] *= (0.09 / r[out])[:, None]
    hang[out, 2] = -(r[out] - 0.09)
    assert shadow_area(hang, faces) == pytest.approx(np.pi * 0.09**2, rel=0.03)
    a = np.linspace(0, 2 * np.pi, 180, endpoint=False)
    for lobes in (4, 6, 9):
        assert count_folds(0.12 + 0.01 * np.cos(lobes * a + 0.3)) == lobes
    assert count_folds(np.full(180, 0.12)) == 0


def test_cusick_soft_and_stiff_ends_of_the_material_range_drape_apart():
    """The two ends of the bend range on a small (12 mm) specimen with the project's
    default recipe (the 2 % strain rule, 60 frames, the stricter static rule) drape
    like chiffon and like a stiff fabric: issue 12 asks for at least 40
    points between them. Measured: DC 23.3 % (1e-6 N*m, 8 folds) and 73.6 % (5e-5
    N*m, 6 folds); the full-size test (bench_cusick.py) 22.1 % and 81.8 %. With the
    earlier recipe (a fixed 10 N/m soft fall for 30 frames) the ends were 52.6 % and
    79.8 %."""
    from garment_ops.drape.cusick import cusick_test

    soft = cusick_test(Material(stretch=949.0, bend=1e-6, shear=95.0), edge_m=0.012)
    stiff = cusick_test(Material(stretch=949.0, bend=5e-5, shear=95.0), edge_m=0.012)
    for r in (soft, stiff):
        assert r.settled and 0.0 < r.drape_coefficient < 1.0
        assert 4 <= r.folds <= 10, r.folds
        assert r.equilibrium_p95_m < 0.015
    assert soft.drape_coefficient <= 0.30, soft.drape_coefficient
    assert stiff.drape_coefficient - soft.drape_coefficient >= 0.40, (soft.drape_coefficient, stiff.drape_coefficient)
    assert soft.folds >= stiff.folds, (soft.folds, stiff.folds)


def test_soft_stiffness_rule_scales_with_the_hang():
    """The drape_strain rule gives rho * g * L / strain, L the farthest a vertex is
    from a support: ~4.4 N/m for a Cusick specimen's 6 cm overhang at 2 %, ten
    times that for a 60 cm hang; a fixed drape_stretch wins; neither: no soft phase."""
    from garment_ops.drape.cusick import DISK_RADIUS_M, specimen_mesh
    from garment_ops.drape.settle import soft_stretch
    from garment_ops.drape.stiffness import DENSITY

    xy, _faces, _ring = specimen_mesh(0.006)
    x = np.c_[xy, np.zeros(len(xy))]
    clamp = np.flatnonzero(np.linalg.norm(xy, axis=1) <= DISK_RADIUS_M + 1e-9)
    rule = DrapeSettings(drape_stretch=None, drape_strain=0.02)
    k = soft_stretch(rule, x, clamp)
    assert k == pytest.approx(DENSITY * 9.81 * 0.06 / 0.02, rel=0.02)
    assert soft_stretch(rule, 10.0 * x, clamp) == pytest.approx(10.0 * k, rel=0.02)
    assert soft_stretch(replace(rule, drape_stretch=7.0), x, clamp) == 7.0
    assert soft_stretch(replace(rule, drape_strain=None), x, clamp) is None
    recipe = DrapeSettings()  # the recipe uses the rule
    assert recipe.drape_stretch is None and soft_stretch(recipe, x, clamp) == pytest.approx(k)


def test_the_measured_alternatives_run_as_a_drape(draper, body):
    """The alternatives bench_equilibrium.py measured (issue 12) stay runnable:
    supports held into the real material and a free relax phase at an
    intermediate stiffness, both in one drape."""
    s = dict(drape_hold_frames=3, relax_stretch=100.0, relax_frames=6)
    r = _drape(draper, body, "skirt", **s)
    assert r.ok, (r.reason, r.quality)
    assert r.frames > DrapeSettings().drape_frames + 3 + 1
    assert r.quality.equilibrium_p95_m < 0.015
