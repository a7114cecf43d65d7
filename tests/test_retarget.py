"""Style-preserving retargeting (garment_ops.learn.retarget, ``garment retarget``): G' stays in
the parameter box and sewable, its style distance never exceeds the naive design's, results
are deterministic and independent of the batch, the numpy gradient matches torch autograd,
the sewability fallback bisects, the optimiser stays in its trust box, the closed-form style
maps generalise and survive a save, bad input gives clear errors, and the command line writes
its files.

Trains one small skirt model in-process on the synthetic store (as tests/test_learn.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("zarr")
pytest.importorskip("scipy")

from garment_ops.body import make_body, measure, sample_betas  # noqa: E402
from garment_ops.errors import GarmentError, ParameterError  # noqa: E402
from garment_ops.learn import retarget as R  # noqa: E402
from garment_ops.learn.config import TrainConfig  # noqa: E402
from garment_ops.learn.data import index_store, read_samples  # noqa: E402
from garment_ops.learn.model import ModelConfig  # noqa: E402
from garment_ops.learn.train import train_local  # noqa: E402
from garment_ops.patterns import make_sample  # noqa: E402

torch.set_num_threads(1)
N_BODIES = 4


@pytest.fixture(scope="module")
def model(learn_store):
    """A small skirt model (50 epochs, no baseline) on the synthetic store."""
    cfg = TrainConfig(store=learn_store, garment_types=("skirt",), epochs=50, batch_size=16, patience=0,
                      style_epochs=40, baseline=False, model=ModelConfig(s2l_width=128, n_pca=30))
    idx = index_store(learn_store, "skirt", val_fraction=cfg.val_fraction, seed=cfg.seed)
    res, _ = train_local(idx, cfg)
    return res.model


@pytest.fixture(scope="module")
def design(model, learn_store):
    """A test-split skirt: (params dict, material dict, betas (10,)), and N_BODIES seeded target bodies."""
    idx = index_store(learn_store, "skirt")
    s = read_samples(learn_store, "skirt", idx.test[:1], sketches=False)
    params = {sp["name"]: float(v) for sp, v in zip(model.space.param_specs, s.params[0])}
    material = {sp["name"]: float(v) for sp, v in zip(model.space.material_specs, s.material[0])}
    targets = np.stack([sample_betas(np.random.default_rng(100 + k)) for k in range(N_BODIES)])
    return params, material, s.betas[0], targets


@pytest.fixture(scope="module")
def results(model, design):
    params, material, betas, targets = design
    return R.retarget(model, params, material, betas, targets)


def test_retargeted_design_stays_in_the_box_and_is_sewable(model, design, results):
    _, material, _, targets = design
    assert len(results) == N_BODIES
    for r, bt in zip(results, targets):
        assert set(r.params) == {s["name"] for s in model.space.param_specs} and r.material == material
        for s in model.space.param_specs:
            assert s["low"] <= r.params[s["name"]] <= s["high"], (s["name"], r.params[s["name"]])
        assert np.array_equal(r.betas, bt)
        assert r.sewable is True and r.fallback is None and r.note == ""
        # the pattern builds on the target body and its seams close (lengths in the declared ratio)
        smp = make_sample("skirt", r.params, measure(make_body(bt)), r.material, resolution="coarse", betas=bt)
        for st in smp.pattern.stitches:
            la, lb = smp.pattern.stitch_length(st.a), smp.pattern.stitch_length(st.b)
            assert abs(la - st.gather * lb) <= 0.005 * st.gather * lb, st.name
        V = model.template.uv.shape[0]
        assert r.verts.shape == r.naive_verts.shape == (V, 3) and r.verts.dtype == np.float32
        assert 1 <= r.iterations <= R.DEFAULT_MAX_ITER and r.evaluations >= r.iterations


def test_style_distance_is_never_above_the_naive_designs(model, design, results):
    params, material, betas, targets = design
    lower = 0
    for r in results:
        assert r.metric == R.DEFAULT_METRIC == "siamese"  # what "auto" is
        assert 0.0 <= r.style_distance <= r.naive_style_distance
        lower += r.style_distance < 0.99 * r.naive_style_distance
    assert lower >= N_BODIES - 1, [(r.naive_style_distance, r.style_distance) for r in results]
    # the Siamese metric: the reported distances are those of the model's style embedding of the drapes
    src = model.style(R.source_drape(model, params, material, betas))[0]
    for r in results:
        d = np.linalg.norm(model.style(r.verts)[0] - src)
        dn = np.linalg.norm(model.style(r.naive_verts)[0] - src)
        assert d == pytest.approx(r.style_distance, rel=1e-3, abs=1e-4)
        assert dn == pytest.approx(r.naive_style_distance, rel=1e-3, abs=1e-4)
    # the params map: those of its embedding of the designs (G', B') and (G, B)
    sm, sp = model.style_maps["params"], model.space

    def emb(p, b):
        g = np.array([[p[s["name"]] for s in sp.param_specs]])
        mt = np.array([[material[s["name"]] for s in sp.material_specs]])
        return sm.embed(sp.normalise(g, mt, np.asarray(b)[None]))[0]

    src = emb(params, betas)
    for r, bt in zip(R.retarget(model, params, material, betas, targets[:2], metric="params"), targets):
        assert r.metric == "params" and 0.0 <= r.style_distance <= r.naive_style_distance
        assert np.linalg.norm(emb(r.params, bt) - src) == pytest.approx(r.style_distance, rel=1e-6, abs=1e-9)
        assert np.linalg.norm(emb(params, bt) - src) == pytest.approx(r.naive_style_distance, rel=1e-6, abs=1e-9)
    # on the source body itself the design is already optimal: nothing moves
    for metric in R.METRICS:
        same = R.retarget(model, params, material, betas, betas, metric=metric)[0]
        assert same.naive_style_distance == pytest.approx(0.0, abs=1e-9)
        assert same.style_distance == pytest.approx(0.0, abs=1e-9)
        assert same.params == pytest.approx(params, rel=1e-9, abs=1e-12)


def test_closed_form_style_maps_generalise_and_round_trip(model, learn_store, tmp_path):
    """The maps fitted at the end of training: their distances are the ridge's predicted HOG
    distances in the Siamese unit, they correlate with HOG distances of validation pairs about
    as well as with training ones, and a saved model keeps them (an older model has none)."""
    from garment_ops.learn.features import hog_features
    from garment_ops.learn.model import GarmentModel
    from garment_ops.learn.ridge import fit_ridge_cv
    from garment_ops.learn.stylemap import FILE, pair_correlation

    assert set(model.style_maps) == {"params", "mesh"}
    scale = model.meta["style_hog_scale"]
    for sp, sm in model.style_maps.items():
        # the validation part of this synthetic store is 3-4 drapes (a handful of pairs): the bound on
        # validation pairs is tested on real drapes in tests/test_stylemap.py; here, that training fitted them
        f = sm.figures
        assert 0.3 < f["train_corr"] <= 1.0 and np.isfinite(f["val_corr"]), (sp, f)
        assert model.meta["style_maps"][sp] == {"alpha": sm.alpha, **f}
    # e(x) - e(x') is (x - x') W / scale for the ridge W the map was built from
    idx = index_store(learn_store, "skirt", val_fraction=model.meta["train_config"]["val_fraction"], seed=0)
    tr, va = (read_samples(learn_store, "skirt", rows) for rows in (idx.train, idx.val))
    p = model.space.normalise(tr.params, tr.material, tr.betas)
    h = hog_features(tr.sketches[:, 0]).astype(np.float64)
    ridge = fit_ridge_cv(p, h)
    assert ridge.alpha == pytest.approx(model.style_maps["params"].alpha)
    e, y = model.style_maps["params"].embed(p[:6]), ridge.predict(p[:6])
    np.testing.assert_allclose(np.linalg.norm(e[1:] - e[0], axis=1) * scale, np.linalg.norm(y[1:] - y[0], axis=1),
                               rtol=1e-6)
    vp = model.space.normalise(va.params, va.material, va.betas)
    vh = hog_features(va.sketches[:, 0])
    assert pair_correlation(model.style_maps["params"].embed(vp), vh) == pytest.approx(
        model.style_maps["params"].figures["val_corr"], rel=1e-6)
    # saved and loaded: the same maps; without the file (an older model): none, and "auto" is the Siamese metric
    model.save(tmp_path / "m")
    back = GarmentModel.load(tmp_path / "m")
    for sp, sm in model.style_maps.items():
        np.testing.assert_array_equal(back.style_maps[sp].proj, sm.proj)
        assert back.style_maps[sp].figures == pytest.approx(sm.figures)
    (tmp_path / "m" / FILE).unlink()
    old = GarmentModel.load(tmp_path / "m")
    assert old.style_maps == {}
    assert R._metric(old, "auto") == "siamese"
    for metric in ("params", "both"):
        with pytest.raises(ParameterError, match="has no params style map"):
            R._metric(old, metric)


@pytest.mark.parametrize("metric, radius", [("siamese", 0.05), ("siamese", 1.0), ("params", 0.1), ("both", 0.2)])
def test_the_optimiser_never_leaves_its_trust_box(model, design, metric, radius):
    params, material, betas, targets = design
    sp = model.space
    g0 = np.array([[params[s["name"]] for s in sp.param_specs]])
    mt = np.array([[material[s["name"]] for s in sp.material_specs]])
    u0 = sp.normalise(g0, mt, betas[None])[0, sp.slices()["garment"]]
    moved = 0.0
    for r in R.retarget(model, params, material, betas, targets, metric=metric, trust_radius=radius):
        g = np.array([[r.params[s["name"]] for s in sp.param_specs]])
        u = sp.normalise(g, mt, betas[None])[0, sp.slices()["garment"]]
        assert np.all(u >= -1e-12) and np.all(u <= 1 + 1e-12)
        assert np.abs(u - u0).max() <= radius + 1e-9, (metric, radius, np.abs(u - u0).max())
        assert r.style_distance <= r.naive_style_distance
        moved = max(moved, float(np.abs(u - u0).max()))
    assert moved > 0.5 * min(radius, 0.1), (metric, radius, moved)  # the box binds or the optimum is inside it


def test_same_input_same_output_and_the_batch_is_per_body(model, design, results):
    params, material, betas, targets = design
    again = R.retarget(model, params, material, betas, targets)
    for a, b in zip(results, again):
        assert a.params == b.params and np.array_equal(a.verts, b.verts) and a.style_distance == b.style_distance
    for k in (0, N_BODIES - 1):
        one = R.retarget(model, params, material, betas, targets[k])[0]
        assert one.params == results[k].params
        assert np.array_equal(one.verts, results[k].verts) and np.array_equal(one.naive_verts, results[k].naive_verts)
        assert one.style_distance == results[k].style_distance and one.iterations == results[k].iterations
    # vector input in the model's order gives the same as the dict
    vec = R.retarget(model, [params[s["name"]] for s in model.space.param_specs],
                     [material[s["name"]] for s in model.space.material_specs], betas, targets[0])[0]
    assert vec.params == results[0].params


@pytest.mark.parametrize("metric", ["siamese", "mesh", "params", "both"])
def test_numpy_gradient_matches_torch_autograd(model, design, metric):
    fast, ref = R._style_of_design(model, "numpy", metric), R._style_of_design(model, "torch", metric)
    kinds = (R._Both,) if metric == "both" else (R._NumpyPath, R._TorchPath)
    assert isinstance(fast, kinds[0]) and isinstance(ref, kinds[-1])
    gs = model.space.slices()["garment"]
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(3):
        u = rng.random(model.space.dim)
        s0 = ref.embed(rng.random(model.space.dim))[0] + 0.1 * rng.standard_normal(ref.embed(u).shape[1])
        (la, ga), (lb, gb) = fast.loss_grad(u, gs, s0), ref.loss_grad(u, gs, s0)
        assert la == pytest.approx(lb, rel=1e-10)
        np.testing.assert_allclose(ga, gb, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(fast.embed(u), ref.embed(u), rtol=1e-10, atol=1e-12)
        # and a finite difference agrees with both
        j, h = 2, 1e-6
        up, um = u.copy(), u.copy()
        up[gs.start + j] += h
        um[gs.start + j] -= h
        lp, lm = fast.loss_grad(up, gs, s0)[0], fast.loss_grad(um, gs, s0)[0]
        if abs((lp - la) - (la - lm)) > 1e-3 * abs(lp - lm) + 1e-12:
            continue  # a ReLU switches within h of u: the loss has a kink there
        assert (lp - lm) / (2 * h) == pytest.approx(ga[j], rel=1e-4, abs=1e-6)
        checked += 1
    assert checked >= 2
    params, material, betas, targets = design
    a = R.retarget(model, params, material, betas, targets[0], backend="torch", metric=metric)[0]
    b = R.retarget(model, params, material, betas, targets[0], backend="numpy", metric=metric)[0]
    assert a.style_distance == pytest.approx(b.style_distance, rel=1e-3)


def test_proximity_keeps_the_design_nearer_the_naive_one(model, design):
    params, material, betas, targets = design
    span = np.array([s["high"] - s["low"] for s in model.space.param_specs])
    naive = np.array([params[s["name"]] for s in model.space.param_specs])
    moves, dists = [], []
    for w in (0.0, 0.3, 100.0):
        r = R.retarget(model, params, material, betas, targets[1], proximity=w)[0]
        moves.append(np.linalg.norm((np.array([r.params[s["name"]] for s in model.space.param_specs]) - naive) / span))
        dists.append(r.style_distance)
        assert r.style_distance <= r.naive_style_distance
    assert moves[0] > moves[1] > moves[2] and moves[2] < 0.01
    assert dists[0] <= dists[1] + 1e-9 <= dists[2] + 2e-9


def test_unsewable_optimum_falls_back_towards_the_naive_design(model, design, results, monkeypatch):
    params, material, betas, targets = design
    naive = np.array([params[s["name"]] for s in model.space.param_specs])
    opt = np.array([results[0].params[s["name"]] for s in model.space.param_specs])
    span = np.array([s["high"] - s["low"] for s in model.space.param_specs])
    reach = np.abs((opt - naive) / span).max()
    assert reach > 0

    def half_way(m, g_units, *_):  # "not sewable" beyond 40 % of the way to the optimum
        return "too far" if np.abs((g_units - naive) / span).max() > 0.4 * reach else ""

    monkeypatch.setattr(R, "_sewable", half_way)
    r = R.retarget(model, params, material, betas, targets[0])[0]
    assert r.sewable is True and r.note == "too far"
    assert 0.4 - 2.0 ** -R.BISECT_STEPS <= r.fallback <= 0.4
    got = np.array([r.params[s["name"]] for s in model.space.param_specs])
    np.testing.assert_allclose(got, naive + r.fallback * (opt - naive), rtol=1e-9, atol=1e-12)
    assert r.style_distance <= r.naive_style_distance

    monkeypatch.setattr(R, "_sewable", lambda *_: "never sewable")
    r = R.retarget(model, params, material, betas, targets[0])[0]
    assert r.sewable is False and "neither" in r.note
    skipped = R.retarget(model, params, material, betas, targets[0], check_sewable=False)[0]
    assert skipped.sewable is None and skipped.params == results[0].params


@pytest.mark.parametrize("change, match", [
    (dict(params={"pocket": 1.0}), "unknown skirt parameter.*pocket"),
    (dict(params={"length": float("nan")}), "length is nan"),
    (dict(params={"length": 9.0}), r"length = 9 is out of range \[0.22, 0.5\]"),
    (dict(params={"length": "long"}), "length must be a number"),
    (dict(params=[0.3, 0.0]), "skirt takes 11 values"),
    (dict(material={"stretch": 1.0}), "material parameter stretch = 1 is out of range"),
    (dict(betas=np.zeros(9)), "source body: body betas: expected 10 values"),
    (dict(betas=np.full(10, 3.0)), r"source body: body betas\[0\] = 3 is out of range"),
    (dict(targets=np.zeros((2, 9))), r"target bodies must be \(n, 10\)"),
    (dict(targets=np.zeros((0, 10))), "1 to 1024 bodies"),
    (dict(targets=[[0.0] * 9 + [1.5]]), r"target body 0: body betas\[9\] = 1.5 is out of range"),
    (dict(targets=[[0.0] * 9 + [float("nan")]]), r"target body 0: body betas\[9\] is nan"),
    (dict(max_iter=0), "max_iter must be an integer"),
    (dict(backend="gpu"), "backend must be"),
    (dict(proximity=-1.0), "proximity must be a number"),
    (dict(trust_radius=0.0), r"trust_radius must be a number in \(0, 1\]"),
    (dict(metric="hog"), "metric must be one of auto, params, mesh, siamese, both"),
])
def test_bad_inputs_are_named(model, design, change, match):
    params, material, betas, targets = design
    kw = dict(params=params, material=material, betas=betas, targets=targets[:1])
    opts = {k: change.pop(k) for k in ("max_iter", "backend", "proximity", "trust_radius", "metric") if k in change}
    kw.update(change)
    with pytest.raises(ParameterError, match=match):
        R.retarget(model, kw["params"], kw["material"], kw["betas"], kw["targets"], **opts)


def test_cli_writes_the_files(model, design, tmp_path, capsys):
    from garment_ops.cli import main

    params, material, betas, _ = design
    model.save(tmp_path / "models" / "skirt")
    f = tmp_path / "design.json"
    f.write_text(json.dumps({"params": params, "material": material}))
    out = tmp_path / "out"
    b = ",".join(f"{x:.6f}" for x in betas)
    rc = main(["retarget", "--type", "skirt", "--params", str(f), f"--betas={b}", "--to-body-seeds", "3,4",
               "--model", str(tmp_path / "models"), "--out", str(out), "--trust-radius", "0.1", "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert len(summary["targets"]) == 2 and summary["garment_type"] == "skirt"
    assert summary["trust_radius"] == 0.1 and summary["metric"] == "auto"
    for r in summary["targets"]:  # --trust-radius holds each parameter within 10 % of its range
        for spec in model.space.param_specs:
            span = float(spec["high"]) - float(spec["low"])
            assert abs(r["params"][spec["name"]] - params[spec["name"]]) <= 0.1 * span + 1e-6, spec["name"]
    for i in range(2):
        r = json.loads((out / f"retarget_{i}.json").read_text())
        assert set(r["params"]) == set(params) and len(r["betas"]) == 10
        assert r["style_distance"] <= r["naive_style_distance"]
        np.testing.assert_allclose(r["betas"], sample_betas(np.random.default_rng(3 + i)))
        for name in (f"drape_{i}.obj", f"naive_{i}.obj"):
            text = (out / name).read_text()
            assert text.count("\nv ") == text.count("\nvt ") == model.template.uv.shape[0]
    assert (out / "summary.json").exists() and (out / "source.obj").exists()
    # the human table, with explicit target betas (two bodies in one flag)
    rc = main(["retarget", "--type", "skirt", "--params", str(f), f"--betas={b}",
               "--to-betas", "0,0,0,0,0,0,0,0,0,0;0.5,0,0,0,0,0,0,0,0,0", "--model", str(tmp_path / "models"),
               "--out", str(tmp_path / "out2")])
    text = capsys.readouterr().out
    assert rc == 0 and "retargeted to 2 bodies" in text and (tmp_path / "out2" / "drape_1.obj").exists()
    # a pattern.json of 'garment pattern' carries its body: no --betas needed; another type's is refused
    pj = tmp_path / "pattern.json"
    pj.write_text(json.dumps({"garment_type": "skirt", "parameters": {k: {"value": v} for k, v in params.items()},
                              "material": {k: {"value": v} for k, v in material.items()},
                              "body_betas": [float(x) for x in betas]}))
    rc = main(["retarget", "--type", "skirt", "--params", str(pj), "--to-body-seeds", "5",
               "--model", str(tmp_path / "models"), "--out", str(tmp_path / "out3"), "--json"])
    got = json.loads(capsys.readouterr().out)
    assert rc == 0 and got["source"]["betas"] == pytest.approx([float(x) for x in betas])
    assert main(["retarget", "--type", "kimono", "--params", str(pj), "--to-body-seeds", "5",
                 "--model", str(tmp_path / "models"), "--out", str(tmp_path / "out4")]) == 2
    assert "describes a 'skirt', not a kimono" in capsys.readouterr().err


@pytest.mark.parametrize("argv, match", [
    (["--to-betas", "0,0,0"], "--to-betas body 0: expected 10"),
    (["--to-betas", "0,0,0,0,0,0,0,0,0,2"], r"--to-betas body 0: body betas\[9\] = 2 is out of range"),
    (["--to-body-seeds", "x"], "seed"),
    (["--to-body-seeds", "1", "--model", "MISSING"], "no skirt model in"),
    (["--to-body-seeds", "1", "--metric", "cosine"], "metric must be one of auto, params, mesh, siamese, both"),
    (["--to-body-seeds", "1", "--trust-radius", "0"], r"trust_radius must be a number in \(0, 1\]"),
])
def test_cli_bad_flags_exit_2_with_one_line(model, design, tmp_path, capsys, argv, match):
    from garment_ops.cli import main

    params, _, _, _ = design
    model.save(tmp_path / "m")
    f = tmp_path / "d.json"
    f.write_text(json.dumps(params))
    args = ["retarget", "--type", "skirt", "--params", str(f), "--betas", "0,0,0,0,0,0,0,0,0,0",
            "--out", str(tmp_path / "o")]
    if "--model" not in argv:
        args += ["--model", str(tmp_path / "m")]
    rc = main(args + [a.replace("MISSING", str(tmp_path / "none")) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and err.startswith("garment retarget: error:"), err
    import re

    assert re.search(match, err), err
    # a usage error (an unknown flag) is one line too
    with pytest.raises(SystemExit) as exc:
        main(args + ["--bogus"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1
