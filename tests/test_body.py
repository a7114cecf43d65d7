"""Tests of the body shape space (garment_ops.body), using only the shipped basis."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from garment_ops.body import (
    BETA_BOUND,
    NUM_BETAS,
    Body,
    collision_proxy,
    girth_at,
    load_basis,
    make_body,
    measure,
    sample_betas,
    validate_betas,
    write_obj,
)
from garment_ops.body.geometry import closest_points_on_mesh, mesh_edges, vertex_normals, winding_numbers
from garment_ops.errors import ParameterError

REPO = Path(__file__).resolve().parents[1]

# Plausible adult women (generous: the box corners are the most extreme bodies allowed).
PLAUSIBLE_CM = {
    "height_cm": (140.0, 190.0),
    "chest_cm": (68.0, 140.0),
    "waist_cm": (50.0, 130.0),
    "hip_cm": (78.0, 150.0),
    "arm_length_cm": (35.0, 60.0),
    "shoulder_width_cm": (24.0, 45.0),
    "neck_cm": (26.0, 48.0),
    "upper_arm_cm": (18.0, 45.0),
    "wrist_cm": (10.0, 22.0),
}
# Bodies drawn by sample_betas are tighter than the corners.
SAMPLED_CM = {
    "height_cm": (145.0, 180.0),
    "chest_cm": (75.0, 120.0),
    "waist_cm": (55.0, 115.0),
    "hip_cm": (85.0, 130.0),
}


def _check_order(m) -> None:
    """Landmark heights in anatomical order (cm)."""
    assert 0 < m.knee_z_cm < m.crotch_z_cm < m.hip_z_cm < m.waist_z_cm < m.chest_z_cm
    assert m.chest_z_cm < m.armpit_z_cm < m.shoulder_z_cm < m.neck_base_z_cm < m.height_cm
    assert m.waist_cm < m.hip_cm  # (heavy bodies may have a waist above the bust girth)
    assert m.wrist_cm < m.upper_arm_cm < m.neck_cm


def _slopes(key: str, h: float = 0.5) -> np.ndarray:
    """Central finite-difference slope of one measurement along each component (cm per unit B)."""
    out = np.empty(NUM_BETAS)
    for i in range(NUM_BETAS):
        e = np.zeros(NUM_BETAS)
        e[i] = h
        out[i] = (getattr(measure(make_body(e)), key) - getattr(measure(make_body(-e)), key)) / (2 * h)
    return out


@pytest.fixture(scope="module")
def height_slopes():
    return _slopes("height_cm")


@pytest.fixture(scope="module")
def waist_slopes():
    return _slopes("waist_cm")


def test_import_reads_nothing():
    code = "import garment_ops.body as b; print(b.load_basis.cache_info().currsize)"
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


def test_shipped_basis_and_provenance():
    basis = load_basis()
    assert basis.num_betas == NUM_BETAS
    assert basis.mean_verts.shape == (13348, 3) and basis.dir_verts.shape == (NUM_BETAS, 13348, 3)
    assert basis.meta["source"] == "anny" and basis.meta["anny_version"] == "0.6.2"
    assert basis.meta["topology"] == "anny-noeyes-notongue"
    assert isinstance(basis.meta["seed"], int)
    assert basis.meta["variance_kept"] > 0.99
    npz = REPO / "garment_ops" / "body" / "data" / "body_basis.npz"
    assert npz.stat().st_size < 5e6


def test_mean_body_conventions():
    body = make_body()
    assert isinstance(body, Body)
    assert body.verts.dtype == np.float32 and body.verts.shape == (13348, 3)
    assert body.faces.dtype == np.int32 and body.faces.shape == (26692, 3)
    assert body.betas.shape == (NUM_BETAS,) and not body.betas.any()
    assert body.verts[:, 2].min() == 0.0
    for name in ("neck", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r", "waist", "hip_l", "hip_r"):
        assert body.joints[name].shape == (3,)
    j = body.joints
    # +x is the model's left, z up, the body faces -y.
    assert j["shoulder_l"][0] > 0 > j["shoulder_r"][0]
    assert j["neck"][2] > j["shoulder_l"][2] > j["elbow_l"][2] > j["wrist_l"][2]
    assert j["waist"][2] > j["hip_l"][2]
    nose_y = body.verts[body.verts[:, 2] > body.verts[:, 2].max() - 0.15, 1].min()
    assert nose_y < j["neck"][1] - 0.05
    # Left-right symmetry of the joints.
    assert np.allclose(j["elbow_l"] * [-1, 1, 1], j["elbow_r"], atol=2e-3)
    # A-pose: upper arms about 45 deg below horizontal.
    d = j["elbow_l"] - j["shoulder_l"]
    assert math.degrees(math.atan2(-d[2], d[0])) == pytest.approx(45.0, abs=0.5)


def test_mesh_is_watertight_and_outward():
    body = make_body(np.full(NUM_BETAS, 0.5))
    edges, face_edges = mesh_edges(body.faces)
    counts = np.bincount(face_edges.ravel(), minlength=len(edges))
    assert (counts == 2).all()
    assert len(body.verts) - len(edges) + len(body.faces) == 2  # genus 0
    tri = body.verts[body.faces].astype(np.float64)
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    assert 0.04 < volume < 0.1  # m^3, outward orientation


def test_evaluation_is_linear_up_to_the_floor_shift():
    rng = np.random.default_rng(7)
    a, b = sample_betas(rng), sample_betas(rng)
    ba, bb, bm = make_body(a), make_body(b), make_body((a + b) / 2)

    def raw(body):
        v = body.verts.astype(np.float64)
        v[:, 2] += body.floor_offset_m
        return v

    assert np.abs(raw(bm) - (raw(ba) + raw(bb)) / 2).max() < 1e-5
    for k in bm.joints:
        ja = ba.joints[k] + [0, 0, ba.floor_offset_m]
        jb = bb.joints[k] + [0, 0, bb.floor_offset_m]
        assert np.allclose(bm.joints[k] + [0, 0, bm.floor_offset_m], (ja + jb) / 2, atol=1e-5)
    for body in (ba, bb, bm):
        assert body.verts[:, 2].min() == 0.0


def test_height_component_is_monotonic(height_slopes):
    i = int(np.argmax(np.abs(height_slopes)))
    assert i == 0 and height_slopes[0] > 0  # the first component is stature, +B_0 taller
    heights = []
    for t in np.linspace(-BETA_BOUND, BETA_BOUND, 7):
        e = np.zeros(NUM_BETAS)
        e[i] = t
        heights.append(measure(make_body(e)).height_cm)
    steps = np.diff(heights) * np.sign(height_slopes[i])
    assert (steps > 0.5).all(), heights
    assert abs(heights[-1] - heights[0]) > 10.0


def test_girth_component_is_monotonic(waist_slopes):
    i = int(np.argmax(np.abs(waist_slopes)))
    rows = []
    for t in np.linspace(-BETA_BOUND, BETA_BOUND, 7):
        e = np.zeros(NUM_BETAS)
        e[i] = t
        m = measure(make_body(e))
        rows.append((m.waist_cm, m.hip_cm, m.chest_cm, m.height_cm))
    rows = np.array(rows) * np.sign(waist_slopes[i])
    assert (np.diff(rows[:, 0]) > 0.5).all()  # waist
    assert (np.diff(rows[:, 1]) > 0.2).all()  # hip follows
    assert (np.diff(rows[:, 2]) > 0.2).all()  # chest follows
    assert np.ptp(rows[:, 3]) < 3.0  # the girth component leaves height alone


def test_sampled_bodies_are_plausible():
    rng = np.random.default_rng(2024)
    for _ in range(12):
        b = sample_betas(rng)
        m = measure(make_body(b))
        for key, (lo, hi) in SAMPLED_CM.items():
            assert lo <= getattr(m, key) <= hi, (key, getattr(m, key), b)
        for key, (lo, hi) in PLAUSIBLE_CM.items():
            assert lo <= getattr(m, key) <= hi, (key, getattr(m, key), b)
        _check_order(m)


def _extreme_corners(slopes_by_key: dict[str, np.ndarray]) -> list[np.ndarray]:
    corners = []
    for s in slopes_by_key.values():
        sign = np.where(s >= 0, 1.0, -1.0)
        corners += [BETA_BOUND * sign, -BETA_BOUND * sign]
    return corners


def test_extreme_corners_are_plausible(height_slopes, waist_slopes):
    # The corners of the box that maximise / minimise height and waist (to first
    # order); the build checks all 1024 corners.
    slopes = {"height_cm": height_slopes, "waist_cm": waist_slopes}
    for b in _extreme_corners(slopes):
        body = make_body(b)
        m = measure(body)
        for key, (lo, hi) in PLAUSIBLE_CM.items():
            assert lo <= getattr(m, key) <= hi, (key, getattr(m, key), b)
        _check_order(m)


@pytest.mark.parametrize("which", ["heavy", "tall", "short"])
def test_arms_do_not_enter_the_torso_at_extreme_corners(which, waist_slopes, height_slopes):
    s = waist_slopes if which == "heavy" else height_slopes * (1 if which == "tall" else -1)
    body = make_body(BETA_BOUND * np.where(s >= 0, 1.0, -1.0))
    basis = load_basis()
    arm = np.flatnonzero((basis.arm_weight > 0.95) & (basis.mean_verts[:, 2] < basis.mean_verts[basis.landmarks["armpit_l"], 2]))
    arm = arm[:: max(1, len(arm) // 120)]
    # Points 2 mm inside the arm surface: winding number ~1 (inside the arm only);
    # ~2 where the arm had entered the torso.
    inner = body.verts[arm] - 2e-3 * vertex_normals(body.verts, body.faces)[arm]
    w = winding_numbers(inner, body.verts, body.faces, chunk=8)
    assert w.min() > 0.5 and w.max() < 1.5


def test_sampler_is_seeded_and_bounded():
    a = sample_betas(np.random.default_rng(11))
    b = sample_betas(np.random.default_rng(11))
    c = sample_betas(np.random.default_rng(12))
    assert a.shape == (NUM_BETAS,) and a.dtype == np.float64
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    rng = np.random.default_rng(0)
    s = np.array([sample_betas(rng) for _ in range(4000)])
    assert np.abs(s).max() <= BETA_BOUND
    assert np.abs(s.mean(axis=0)).max() < 0.05
    # Truncated standard normal: sd below 1, and the box edges are reached.
    assert (s.std(axis=0) < 1.0).all() and (np.abs(s).max(axis=0) > 0.95 * BETA_BOUND).all()


@pytest.mark.parametrize(
    "betas, fragment",
    [
        ([0.0] * 9, "expected 10 values, got 9"),
        ([0.0] * 11, "expected 10 values, got 11"),
        ([[0.0] * 10], "expected 10 values"),
        ([0.0] * 3 + [float("nan")] + [0.0] * 6, "betas[3] is nan"),
        ([0.0] * 9 + [float("inf")], "betas[9] is inf"),
        ([0.0] * 4 + [BETA_BOUND + 0.5] + [0.0] * 5, f"betas[4] = {BETA_BOUND + 0.5:g} is out of range"),
        ([-BETA_BOUND - 1.0] + [0.0] * 9, f"|beta| <= {BETA_BOUND:g}"),
        (["a"] * 10, "must be 10 numbers"),
    ],
)
def test_validation_errors(betas, fragment):
    with pytest.raises(ParameterError) as err:
        validate_betas(betas)
    assert fragment in str(err.value)
    with pytest.raises(ParameterError):
        make_body(betas)


def test_validation_accepts_the_box():
    b = validate_betas([BETA_BOUND, -BETA_BOUND] * 5)
    assert b.dtype == np.float64 and b.shape == (NUM_BETAS,)


def test_proxy_is_watertight_and_follows_the_body():
    rng = np.random.default_rng(5)
    shapes = [np.zeros(NUM_BETAS), sample_betas(rng), np.full(NUM_BETAS, BETA_BOUND), np.full(NUM_BETAS, -BETA_BOUND)]
    for b in shapes:
        body = make_body(b)
        pv, pf = collision_proxy(body)
        assert pv.dtype == np.float32 and pf.dtype == np.int32
        assert 6000 <= len(pf) <= 10000
        edges, face_edges = mesh_edges(pf)
        assert (np.bincount(face_edges.ravel(), minlength=len(edges)) == 2).all()
        assert len(pv) - len(edges) + len(pf) == 2
        # Consistent orientation: each directed edge appears once.
        directed = np.concatenate([pf[:, [0, 1]], pf[:, [1, 2]], pf[:, [2, 0]]])
        assert len(np.unique(directed, axis=0)) == len(directed)
        tri = pv[pf].astype(np.float64)
        assert np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() > 0
        # Proxy vertices lie on the full body surface ...
        _, _, d = closest_points_on_mesh(pv[::4], body.verts, body.faces)
        assert d.max() < 2e-3
        # ... and the full body is within a few mm of the proxy surface.
        _, _, d = closest_points_on_mesh(body.verts[::7], pv, pf)
        assert np.percentile(d, 99) < 3e-3 and d.max() < 8e-3


def test_girth_at_matches_measure():
    body = make_body()
    m = measure(body)
    assert girth_at(body, m.chest_z_cm) == pytest.approx(m.chest_cm, abs=0.05)
    assert girth_at(body, m.waist_z_cm) == pytest.approx(m.waist_cm, abs=0.05)
    assert girth_at(body, m.waist_z_cm) < girth_at(body, m.hip_z_cm)
    for z in (-1.0, 0.0, m.height_cm + 1.0, float("nan")):
        with pytest.raises(ParameterError):
            girth_at(body, z)


def test_measurement_values_of_the_mean_body():
    m = measure(make_body())
    for key, (lo, hi) in PLAUSIBLE_CM.items():
        assert lo <= getattr(m, key) <= hi, (key, getattr(m, key))
    _check_order(m)
    assert m.shoulder_joint_cm[0] > 0 and m.elbow_joint_cm[0] > m.shoulder_joint_cm[0]
    d = json.loads(json.dumps(m.to_dict()))
    assert d["height_cm"] == m.height_cm and len(d["wrist_joint_cm"]) == 3


def test_write_obj_round_trip(tmp_path):
    body = make_body()
    path = write_obj(tmp_path / "b.obj", body.verts, body.faces)
    lines = path.read_text().splitlines()
    v = np.array([[float(x) for x in s.split()[1:]] for s in lines if s.startswith("v ")])
    f = np.array([[int(x) for x in s.split()[1:]] for s in lines if s.startswith("f ")])
    assert v.shape == body.verts.shape and np.abs(v - body.verts).max() < 1e-6
    assert np.array_equal(f - 1, body.faces)


# ---------------------------------------------------------------- command line


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "garment_ops.cli", "body", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_seed_json(tmp_path):
    out = tmp_path / "body.obj"
    r = _cli("--seed", "3", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in ("betas", "height_cm", "chest_cm", "waist_cm", "hip_cm", "arm_length_cm", "neck_cm", "crotch_z_cm"):
        assert key in d
    assert d["betas"] == sample_betas(np.random.default_rng(3)).tolist()
    assert d["height_cm"] == pytest.approx(measure(make_body(d["betas"])).height_cm)
    assert sum(1 for s in out.read_text().splitlines() if s.startswith("v ")) == 13348


def test_cli_betas_summary(tmp_path):
    out = tmp_path / "b.obj"
    r = _cli("--betas", ",".join(["0.5"] + ["0"] * 9), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "height" in r.stdout and "waist" in r.stdout and out.exists()
    # Negative values: space-separated, or --betas=... when the first one is negative.
    for args in (["--betas", "-0.5", *["0.25"] * 9], ["--betas=-0.5," + ",".join(["0.25"] * 9)]):
        r = _cli(*args, "--out", str(out), "--json")
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["betas"] == [-0.5] + [0.25] * 9


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--betas", "1,2,3"], "expected 10"),
        (["--betas", ",".join(["0"] * 9 + ["nan"])], "betas[9] is nan"),
        (["--betas", ",".join(["9"] + ["0"] * 9)], "out of range"),
        (["--betas", ",".join(["x"] * 10)], "not a number"),
        (["--out", "/nonexistent-dir/sub/b.obj"], "/nonexistent-dir/sub/b.obj"),
    ],
)
def test_cli_bad_input(tmp_path, args, fragment):
    if "--out" not in args:
        args = [*args, "--out", str(tmp_path / "b.obj")]
    r = _cli(*args)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and fragment in r.stderr, r.stderr


def test_foreign_meshes_are_refused():
    from types import SimpleNamespace

    from garment_ops.errors import MeshError

    other = SimpleNamespace(verts=np.zeros((4, 3), np.float32), faces=np.array([[0, 1, 2], [0, 2, 3]], np.int32))
    for fn in (measure, collision_proxy, lambda b: girth_at(b, 1.0)):
        with pytest.raises(MeshError, match="not a body of the shape space"):
            fn(other)
