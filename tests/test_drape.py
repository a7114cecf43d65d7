"""Drape tests at coarse resolution: physical invariants, failure reasons, CLI.

One warm Draper for the module (kernels load once). Every assertion is about
the cloth: penetration, seams, strain, where the garment is worn, determinism,
bending changes the folds, bad input gives a clear error or a reason code.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("newton")
pytest.importorskip("warp")

from garment_ops.body import make_body, measure, sample_betas  # noqa: E402
from garment_ops.drape import Draper, Tolerances  # noqa: E402
from garment_ops.drape.quality import fold_count, hem_profile  # noqa: E402
from garment_ops.errors import ParameterError  # noqa: E402
from garment_ops.patterns import make_sample  # noqa: E402
from garment_ops.patterns.material import Material  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TOL = Tolerances()


@pytest.fixture(scope="module")
def draper():
    return Draper()


@pytest.fixture(scope="module")
def bodies():
    return {"mean": make_body(None), "seed3": make_body(sample_betas(np.random.default_rng(3)))}


_cache: dict = {}


def _drape(draper, bodies, garment_type, body_name, material=None):
    key = (garment_type, body_name, material)
    if key not in _cache:
        body = bodies[body_name]
        sample = make_sample(garment_type, measurements=measure(body), material=material, resolution="coarse")
        _cache[key] = (sample, body, draper.drape(sample, body))
    return _cache[key]


def _assert_good(sample, result):
    q = result.quality
    assert result.verts is not None
    assert result.verts.shape == (len(sample.mesh.rest_cm), 3)
    assert np.all(np.isfinite(result.verts))
    assert q.inside_fraction <= TOL.max_inside_fraction, q
    assert q.max_penetration_m <= TOL.max_penetration_m, q
    assert q.seam_gap_m <= TOL.max_seam_gap_m
    for st in sample.stitches:  # welded: both copies at the same place
        assert np.allclose(result.verts[st.a], result.verts[st.b])
    assert q.strain_p99 <= TOL.max_strain_p99 and q.strain_p999 <= TOL.max_strain_p999, q
    assert q.strain_max < 1.0, q  # no edge anywhere near twice its rest length
    assert q.anchor_drop_m <= TOL.max_anchor_drop_m, q
    assert q.on_arms, q
    assert result.status == "ok", (result.reason, q)


@pytest.mark.parametrize("body_name", ["mean", "seed3"])
def test_skirt_drapes_on_two_bodies(draper, bodies, body_name):
    sample, body, result = _drape(draper, bodies, "skirt", body_name)
    _assert_good(sample, result)
    # the waistband is at the waist: its top within 6 cm of the measured waist height
    m = sample.measurements
    assert abs(result.quality.anchor_z_m - m.waist_z_cm / 100.0) < 0.06
    assert result.uv.shape == (len(sample.mesh.rest_cm), 2)


@pytest.mark.parametrize("body_name", ["mean", "seed3"])
@pytest.mark.parametrize("garment_type", ["shirt", "kimono"])
def test_sleeved_garments_drape_on_two_bodies(draper, bodies, garment_type, body_name):
    sample, body, result = _drape(draper, bodies, garment_type, body_name)
    _assert_good(sample, result)
    m = sample.measurements
    # shoulders on the shoulders: the shoulder seams end near shoulder height
    assert abs(result.quality.anchor_z_m - m.shoulder_z_cm / 100.0) < 0.08
    # sleeves round the arms: the upper arm is covered
    assert result.quality.sleeve_offset_m < 0.10


def test_failed_drape_carries_reason_and_figures(draper, bodies):
    """Whatever the outcome, a failed drape never passes as good: it has a reason
    code from the taxonomy and its quality figures."""
    from garment_ops.drape import REASONS

    for key, (sample, body, result) in list(_cache.items()):
        if result.status != "ok":
            assert result.reason in REASONS
            rep = result.report()
            assert rep["status"] == "failed" and rep["quality"]["strain_p99"] is not None
        else:
            assert result.reason is None


def test_same_input_same_vertices(draper, bodies):
    sample, body, first = _drape(draper, bodies, "skirt", "mean")
    again = draper.drape(sample, body)
    assert np.array_equal(first.verts, again.verts)
    assert first.frames == again.frames


def test_bend_stiffness_changes_folds(draper, bodies):
    """A stiff fabric (denim-like, 5e-5 N*m) stands further out from the legs and
    falls in fewer, wider folds than a limp one (chiffon-like, 1e-6 N*m), as a
    Cusick drape test of real fabrics shows. Default resolution: at coarse
    resolution (5 cm edges) both bending lengths (0.9 and 3.2 cm) are below the
    mesh spacing and the folds are set by the mesh. Measured: hem radius 0.158
    vs 0.169 m and 5 vs 4 folds on the mean body, 0.147 vs 0.156 m and 6 vs 4
    on another."""
    body = bodies["mean"]
    m = measure(body)
    out = {}
    for name, bend in (("limp", 1.0e-6), ("stiff", 5.0e-5)):
        sample = make_sample("skirt", measurements=m, material=Material(stretch=900.0, bend=bend, shear=100.0))
        r = draper.drape(sample, body)
        assert r.ok, (name, r.reason)
        out[name] = hem_profile(r.verts.astype(np.float64))
    assert out["stiff"].mean() > out["limp"].mean() + 0.005, (out["stiff"].mean(), out["limp"].mean())
    assert fold_count(out["stiff"]) < fold_count(out["limp"]), (fold_count(out["stiff"]), fold_count(out["limp"]))


def test_flared_hem_falls_into_folds(draper, bodies):
    """Slack cloth drapes: a wide flared skirt is placed as a cone with its hem
    about 0.55 m from the body's axis; hanging, the hem must fall in towards the
    legs in folds. (Settled with the real 950 N/m stiffness from the start, the
    hem stayed at 0.55 m: Style3D's fixed matrix held it as a rigid cone.)"""
    import dataclasses

    from garment_ops.drape.placement import place
    from garment_ops.drape.sewing import sew
    from garment_ops.patterns import GARMENTS

    body = bodies["mean"]
    params = dataclasses.replace(GARMENTS["skirt"].params_cls(), flare=2.2, flare_curve=0.0, length=0.3)
    sample = make_sample("skirt", params, measurements=measure(body), resolution="coarse")
    sewn = sew(sample)
    placed, _ = place(sample, sewn, np.asarray(body.verts, np.float64))
    placed = placed[sewn.weld]
    r = draper.drape(sample, body)
    assert r.ok, r.reason
    before = hem_profile(placed, "coarse")
    after = hem_profile(r.verts.astype(np.float64), "coarse")
    assert after.mean() < 0.7 * before.mean(), (after.mean(), before.mean())
    assert fold_count(after) >= 3


def test_support_vertices():
    """The vertices held during the soft phase: a skirt's waistband, the shoulder
    seams of shirts and kimonos, nothing else."""
    from garment_ops.drape.sewing import sew, support_vertices

    for gtype in ("skirt", "shirt", "kimono"):
        sample = make_sample(gtype, resolution="coarse")
        sewn = sew(sample)
        held = support_vertices(sample, sewn)
        assert held.shape == (sewn.n_sim,) and 0 < held.sum() < 0.35 * sewn.n_sim  # coarse band: 26 %
        ids = np.flatnonzero(np.isin(sewn.weld, np.flatnonzero(held)))
        if gtype == "skirt":
            band = [i for i, p in enumerate(sample.panels) if p.role == "band"]
            band_ids = np.flatnonzero(np.isin(sample.mesh.vertex_panel, band))
            assert np.array_equal(np.flatnonzero(held), np.unique(sewn.weld[band_ids]))
        else:
            z = sample.mesh.rest_cm[ids, 1]
            # shoulder seams sit at the top of the pattern, above the armholes
            assert z.min() > np.percentile(sample.mesh.rest_cm[:, 1], 80)


def test_out_of_range_material_is_a_clear_error(bodies):
    with pytest.raises(ParameterError, match="stretch"):
        make_sample("skirt", measurements=measure(bodies["mean"]), material={"stretch": 1e7}, resolution="coarse")


@pytest.mark.parametrize(
    "broken",
    [
        lambda b: SimpleNamespace(verts=np.full_like(b.verts, np.nan), faces=b.faces),
        lambda b: SimpleNamespace(verts=b.verts, faces=b.faces + len(b.verts)),
        lambda b: SimpleNamespace(verts=b.verts[:3], faces=b.faces[:1]),
    ],
    ids=["nan", "bad-index", "degenerate"],
)
def test_broken_body_is_build_error(draper, bodies, broken):
    body = bodies["mean"]
    sample = make_sample("skirt", measurements=measure(body), resolution="coarse")
    result = draper.drape(sample, broken(body))
    assert result.status == "failed" and result.reason == "build_error"
    assert result.verts is None and result.message


def test_cli_drape_writes_everything(tmp_path):
    out = tmp_path / "d"
    proc = subprocess.run(
        [sys.executable, "-m", "garment_ops.cli", "drape", "skirt", "--resolution", "coarse", "--out", str(out), "--json",
         "--device", "auto"],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    payload = json.loads(proc.stdout)
    for name in ("drape.obj", "body.obj", "pattern.json", "report.json", "preview.png"):
        assert (out / name).stat().st_size > 0, name
    report = json.loads((out / "report.json").read_text())
    assert report["status"] in ("ok", "failed") and "quality" in report and "compile_seconds" in report
    # --device auto: resolved to where the drape ran (the CPU here unless Warp finds CUDA), and every attempt ran there
    from garment_ops.drape.device import cuda_available

    assert report["device"] == ("cuda" if cuda_available() else "cpu")
    assert report["settings"]["device"] == report["device"]
    assert all(h["settings"]["device"] == report["device"] for h in report["history"])
    assert payload["status"] == report["status"]
    text = (out / "drape.obj").read_text()
    assert text.count("\nv ") == report["n_vertices"] and "\nvt " in text


def test_cli_bad_material_exits_2(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "garment_ops.cli", "drape", "skirt", "--material", "bend=1", "--resolution", "coarse",
         "--out", str(tmp_path / "x")],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 2 and "bend" in proc.stderr
