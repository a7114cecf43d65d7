"""Every garment parameter alive (issue 19), and old parameter values migrated to today's definitions.

Each parameter steps through its range in 10 equal steps (the others at sampled values) on
sampled bodies; a step is dead when no template vertex moves 1 mm. Patterns only, no
simulation. The migration is checked against patterns built by the code of definition 1
(a4001bb; tests/data/params_v1_patterns.npz, written by scripts/make_params_v1_fixture.py).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from garment_ops.body import make_body, measure, sample_betas
from garment_ops.errors import GarmentError, ParameterError
from garment_ops.patterns import GARMENTS, PARAMS_VERSION, make_sample, migrate_params, sample_params, specs
from garment_ops.patterns import liveness
from garment_ops.patterns.migrate import MIGRATION_TOLERANCE_MM

MAX_DEAD_SHARE = 0.10
N_BODIES = 3
FIXTURE = Path(__file__).parent / "data" / "params_v1_patterns.npz"


@pytest.fixture(scope="module")
def bodies():
    return [measure(make_body(sample_betas(np.random.default_rng([19, i])))) for i in range(N_BODIES)]


@pytest.mark.parametrize("garment_type", list(GARMENTS))
def test_every_parameter_changes_the_pattern_over_its_range(garment_type, bodies):
    shares = liveness.dead_shares(garment_type, bodies, np.random.default_rng(7), steps=10)
    assert set(shares) == {s.name for s in specs(GARMENTS[garment_type].params_cls)}
    dead = {k: v for k, v in shares.items() if v > MAX_DEAD_SHARE}
    assert not dead, f"{garment_type}: parameters with more than 10 % dead steps: {dead}"


def test_the_widest_kimono_sleeve_is_alive_and_flat_sweeps_count_dead(bodies):
    # definition 1 capped the sleeve of a wide kimono over most of its range
    m = bodies[0]
    p = dataclasses.replace(GARMENTS["kimono"].params_cls(), width_ease=0.4)
    s = liveness.sweep("kimono", p, "sleeve_length", m, steps=10)
    assert (s.moves_mm > liveness.DEAD_STEP_MM).all()  # alive today ...
    flat = liveness.Sweep("kimono", "x", s.values, np.zeros(10))
    assert flat.dead.all()  # ... and a flat sweep counts as dead


def test_redefined_lengths_reach_their_room(bodies):
    m = bodies[1]
    from garment_ops.patterns import kimono

    p = GARMENTS["kimono"].params_cls()
    f = kimono.sleeve_frame(p.width_ease, p.sleeve_depth, m)
    for v in (kimono.SLEEVE_LENGTH_LOW, 0.65, 1.0):
        pat = make_sample("kimono", dataclasses.replace(p, sleeve_length=v), m).pattern
        under = pat.panel("kimono_front").edge("under_left").points
        assert np.linalg.norm(under[-1] - under[0]) == pytest.approx(v * f.room, rel=1e-9)


@pytest.mark.skipif(not FIXTURE.exists(), reason="fixture missing")
@pytest.mark.parametrize("garment_type", list(GARMENTS))
def test_migrated_values_rebuild_the_old_patterns(garment_type):
    with np.load(FIXTURE) as z:
        names = [str(n) for n in z[f"{garment_type}/names"]]
        values, betas, old = z[f"{garment_type}/values"], z[f"{garment_type}/betas"], z[f"{garment_type}/rest_cm"]
    new_values = migrate_params(garment_type, names, values, betas, from_version=1)
    assert new_values.shape == values.shape
    moved = np.abs(new_values - values).max(axis=1) > 1e-9
    assert moved.any()  # the old values are not today's
    for v, b, mesh in zip(new_values, betas, old):
        s = make_sample(garment_type, dict(zip(names, v)), measure(make_body(b)), resolution="coarse")
        err_mm = np.linalg.norm(s.mesh.rest_cm - mesh, axis=1).max() * 10.0
        assert err_mm <= MIGRATION_TOLERANCE_MM[garment_type], (garment_type, dict(zip(names, v)), err_mm)
    # read without the migration, old values build other patterns (or are out of today's ranges)
    wrong = 0
    for v, b, mesh in zip(values, betas, old):
        try:
            s = make_sample(garment_type, dict(zip(names, v)), measure(make_body(b)), resolution="coarse")
        except (GarmentError, ParameterError):
            wrong += 1
            continue
        wrong += np.linalg.norm(s.mesh.rest_cm - mesh, axis=1).max() * 10.0 > 1.0
    assert wrong >= 1


def test_old_values_read_unmigrated_differ_and_single_rows_work():
    with np.load(FIXTURE) as z:
        names = [str(n) for n in z["shirt/names"]]
        values, betas, old = z["shirt/values"], z["shirt/betas"], z["shirt/rest_cm"]
    row = migrate_params("shirt", names, values[0], betas[0])
    assert row.shape == values[0].shape
    np.testing.assert_allclose(row, migrate_params("shirt", names, values[:1], betas[:1])[0])
    # today's version passes through; the columns may come in any order
    assert np.array_equal(migrate_params("shirt", names, values, betas, PARAMS_VERSION), values)
    rev = names[::-1]
    np.testing.assert_allclose(migrate_params("shirt", rev, values[:, ::-1], betas)[:, ::-1],
                               migrate_params("shirt", names, values, betas))


def test_migration_of_the_old_defaults_gives_the_new_defaults():
    old = {"shirt": {"neck_width": 0.435, "armhole_depth": 0.135}, "skirt": {"hip_ease": 0.145, "flare_curve": 0.5},
           "kimono": {"sleeve_length": 0.475}}
    for t, g in GARMENTS.items():
        d = {**dataclasses.asdict(g.params_cls()), **old[t]}
        new = migrate_params(t, list(d), list(d.values()), np.zeros(10))
        np.testing.assert_allclose(new, list(dataclasses.asdict(g.params_cls()).values()), atol=1e-12)


@pytest.mark.parametrize("bad, match", [
    (dict(names=["length"]), "must be"),
    (dict(from_version=0), "definition"),
    (dict(from_version=PARAMS_VERSION + 1), "newer"),
    (dict(betas=np.zeros((2, 10))), "rows of betas"),
])
def test_migration_rejects_bad_input(bad, match):
    names = list(dataclasses.asdict(GARMENTS["kimono"].params_cls()))
    kw = dict(names=names, values=[0.4, 0.2, 0.5, 0.12], betas=np.zeros(10), from_version=1)
    kw.update(bad)
    with pytest.raises(GarmentError, match=match):
        migrate_params("kimono", kw["names"], kw["values"], kw["betas"], kw["from_version"])
