"""The shared shape space without Ray or MLflow: normalisation, PCA, metrics, the joint
training loop, the Siamese metric, checkpoint resume, save/load, clear errors.

Trains on a synthetic store (conftest.write_synthetic_store: real parameters, bodies,
template topology and sketches; the garments placed round their bodies, unsimulated)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("zarr")

from garment_ops.errors import GarmentError  # noqa: E402
from garment_ops.learn import metrics as MX  # noqa: E402
from garment_ops.learn.config import TrainConfig, from_dict, load_config  # noqa: E402
from garment_ops.learn.data import index_store, read_samples  # noqa: E402
from garment_ops.learn.evaluate import Baselines, evaluate  # noqa: E402
from garment_ops.learn.model import GarmentModel, ModelConfig, ParamSpace  # noqa: E402
from garment_ops.learn.pca import fit_pca  # noqa: E402
from garment_ops.learn.train import Context, fit, new_model, prepare_type, train_local  # noqa: E402

torch.set_num_threads(1)
REPO_DEFAULT = Path(__file__).resolve().parents[1] / "configs" / "train" / "default.yaml"


def small_cfg(store: str, **kw) -> TrainConfig:
    base = dict(store=store, garment_types=("skirt",), epochs=80, batch_size=16, patience=0, style_epochs=60,
                model=ModelConfig(s2l_width=128, n_pca=30))
    base.update(kw)
    return TrainConfig(**base)


@pytest.fixture(scope="module")
def trained(learn_store):
    """One skirt model trained 80 epochs on the synthetic store (shared by several tests)."""
    cfg = small_cfg(learn_store)
    idx = index_store(learn_store, "skirt", val_fraction=cfg.val_fraction, seed=cfg.seed)
    res, prep = train_local(idx, cfg)
    return cfg, idx, res, prep


# ---------------------------------------------------------------- normalisation, PCA, metrics


def test_param_space_round_trip_and_ranges(learn_store):
    idx = index_store(learn_store, "skirt")
    sp = ParamSpace.from_attrs(idx.attrs)
    s = read_samples(learn_store, "skirt", idx.part("all"), sketches=False)
    u = sp.normalise(s.params, s.material, s.betas)
    assert u.shape == (len(s), 11 + 3 + 10) and sp.dim == 24
    assert u.min() >= -1e-9 and u.max() <= 1 + 1e-9
    g, m, b = sp.denormalise(u)
    np.testing.assert_allclose(g, s.params, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(m, s.material, rtol=1e-9)
    np.testing.assert_allclose(b, s.betas, atol=1e-12)
    # material is normalised in log space: the geometric middle of a range maps to 0.5
    mid = np.sqrt(np.array([[300.0 * 3000.0, 1e-6 * 5e-5, 30.0 * 300.0]]))
    np.testing.assert_allclose(sp.normalise(s.params[:1], mid, s.betas[:1])[0, 11:14], 0.5, atol=1e-12)
    # out-of-box values are clipped back into the valid box
    g2, _, b2 = sp.denormalise(np.full((1, 24), 1.7))
    assert np.all(b2 == sp.beta_bound) and np.allclose(g2, [s_["high"] for s_ in sp.param_specs])


def test_index_uses_ok_samples_and_the_store_split(learn_store):
    idx = index_store(learn_store, "skirt", val_fraction=0.1, seed=0)
    from garment_ops.dataset import store as S

    grp = S.open_root(learn_store)["skirt"]
    status, split = grp["status"][:], grp["split"][:]
    for part in (idx.train, idx.val):
        assert (status[part] == S.OK).all() and (split[part] == 0).all()
    assert (status[idx.test] == S.OK).all() and (split[idx.test] == 1).all()
    assert len(idx.train) + len(idx.val) + len(idx.test) == (status == S.OK).sum()
    assert not set(idx.train) & set(idx.val)
    again = index_store(learn_store, "skirt", val_fraction=0.1, seed=0)
    assert np.array_equal(idx.val, again.val)  # seeded


def test_pca_is_fitted_on_the_training_part_only(learn_store):
    cfg = small_cfg(learn_store)
    idx = index_store(learn_store, "skirt", val_fraction=cfg.val_fraction, seed=cfg.seed)
    prep = prepare_type(idx, cfg)
    tr = read_samples(learn_store, "skirt", idx.train, sketches=False)
    te = read_samples(learn_store, "skirt", idx.test, sketches=False)
    np.testing.assert_allclose(prep.pca.mean, tr.verts.reshape(len(tr), -1).mean(0), atol=1e-6)
    both = np.concatenate([tr.verts, te.verts])
    assert not np.allclose(prep.pca.mean, both.reshape(len(both), -1).mean(0), atol=1e-6)
    assert prep.pca.k == min(cfg.model.n_pca, len(tr) - 1)
    rec = prep.pca.decode(prep.pca.encode(tr.verts))
    assert MX.vert_mm(rec, tr.verts) < 1.0  # 30 components of ~30 drapes: near-exact on train
    assert 0.9 < prep.pca.explained <= 1.0
    # k is capped by the number of drapes
    assert fit_pca(tr.verts[:5], 200).k == 4


def test_metrics_on_hand_made_cases():
    assert MX.unit_rms_pct(np.array([[0.1, 0.1]]), np.zeros((1, 2))) == pytest.approx(10.0)
    assert MX.unit_rms_pct(np.array([[0.3, 0.4]]), np.zeros((1, 2))) == pytest.approx(100 * 0.5 / math.sqrt(2))
    v = np.zeros((2, 4, 3))
    w = v.copy()
    w[..., 0] += 0.003  # 3 mm everywhere
    assert MX.vert_mm(w, v) == pytest.approx(3.0)
    assert MX.vert_pct(w, v, scale=0.3) == pytest.approx(1.0)
    lo, hi = np.array([-1.0, -1.0]), np.array([2.0, 3.0])  # range diagonal 5
    assert MX.pca_pct(np.array([[0.5, 0.0]]), np.zeros((1, 2)), lo, hi) == pytest.approx(10.0)


# ---------------------------------------------------------------- training


def test_joint_training_learns_every_mapping_and_the_style_metric(trained, learn_store):
    cfg, idx, res, prep = trained
    h = res.history
    assert len(h) == cfg.epochs and [r["epoch"] for r in h] == list(range(1, cfg.epochs + 1))
    for term in ("p_from_s", "m_from_s", "m_from_p", "p_from_p", "direct_s2m"):
        first, last = h[0][f"train_{term}"], min(r[f"train_{term}"] for r in h[-5:])
        assert last < 0.5 * first, (term, first, last)
    # the style embedding's distances follow the HOG distances of the sketches
    assert res.style["style_train_corr"] > 0.6
    # on the drapes it learnt from, sketch -> mesh beats predicting the mean drape
    tr = read_samples(learn_store, "skirt", idx.train)
    m = res.model
    z = m.encode_sketch(tr.sketches[:, 0])
    pred = np.stack([p.verts for p in m.decode(z)])
    mean = np.broadcast_to(prep.pca.mean.reshape(1, -1, 3), tr.verts.shape)
    assert MX.vert_mm(pred, tr.verts) < 0.6 * MX.vert_mm(mean, tr.verts)


def test_model_queries_shapes_units_and_determinism(trained, learn_store):
    _, idx, res, _ = trained
    m = res.model
    te = read_samples(learn_store, "skirt", idx.test)
    params, material, betas, verts = m.from_sketch(te.sketches[0, 0])
    assert set(params) == {s["name"] for s in m.space.param_specs} and set(material) == {"stretch", "bend", "shear"}
    for s in m.space.param_specs:
        assert s["low"] - 1e-9 <= params[s["name"]] <= s["high"] + 1e-9
    assert betas.shape == (10,) and np.abs(betas).max() <= 1.0
    assert verts.shape == (m.template.uv.shape[0], 3) and verts.dtype == np.float32
    assert 0.0 < verts[:, 2].min() and verts[:, 2].max() < 2.0  # metres, on a standing body
    again = m.from_sketch(te.sketches[0, 0])[3]
    assert np.array_equal(verts, again)
    v1 = m.from_params(params, material, betas)
    v2 = m.from_params(te.params[:2], te.material[:2], te.betas[:2])
    assert v1.shape == verts.shape and v2.shape == (2,) + verts.shape
    z = m.encode(params=te.params[:2], material=te.material[:2], betas=te.betas[:2])
    assert z.shape == (2, m.config.latent_dim)
    assert m.style(v2).shape == (2, m.config.style_dim)
    with pytest.raises(GarmentError, match="unknown skirt parameter"):
        m.from_params({"sleeve": 1.0}, None, np.zeros(10))
    with pytest.raises(GarmentError, match="224x224"):
        m.from_sketch(np.ones((100, 100), np.float32))


def test_saved_model_gives_the_same_outputs(trained, learn_store, tmp_path):
    _, idx, res, _ = trained
    res.model.save(tmp_path / "m")
    back = GarmentModel.load(tmp_path / "m")
    te = read_samples(learn_store, "skirt", idx.test)
    a = res.model.encode_sketch(te.sketches[:, 0])
    b = back.encode_sketch(te.sketches[:, 0])
    assert np.array_equal(a, b)
    assert np.array_equal(res.model.from_params(te.params, te.material, te.betas),
                          back.from_params(te.params, te.material, te.betas))
    assert np.array_equal(res.model.style(te.verts), back.style(te.verts))
    with pytest.raises(GarmentError, match="no model"):
        GarmentModel.load(tmp_path / "nothing")


def test_numpy_networks_answer_what_torch_answers_and_follow_the_weights(trained, learn_store):
    """The sketch query's networks run as numpy (garment_ops.learn.frozen): the same latent
    codes and drapes as torch's eval forward to float32 rounding, on this model's own
    layers (BatchNorm, dropout, the linear path, the HOG's whitening); a weight written in
    place is seen at the next query, and a module in training mode is left to torch."""
    import torch

    _, idx, res, _ = trained
    m = res.model
    te = read_samples(learn_store, "skirt", idx.test)
    x = m.sketch_inputs(te.sketches[:, 0])
    want = m._run(m.net.sketch_latent, x)
    got = m.encode_features(x)
    assert m._numpy_nets() is not None and got.dtype == np.float32
    assert np.abs(got - want).max() <= 1e-5 * np.abs(want).max()
    pm = m._run(lambda z: m.net.l2m(z), want)
    assert np.abs(m.m_to_verts(pm) - np.stack([p.verts for p in m.decode(want)])).max() < 1e-6  # metres
    w = next(m.net.s2l.parameters())  # the first Linear's weight
    with torch.no_grad():
        w.add_(0.05)
        try:
            moved = m.encode_features(x)
            assert np.abs(moved - m._run(m.net.sketch_latent, x)).max() <= 1e-5 * np.abs(moved).max()
            assert np.abs(moved - got).max() > 1e-3
        finally:
            w.sub_(0.05)
    m.net.train()
    try:
        assert m._numpy_nets() is None
    finally:
        m.net.eval()


def test_evaluation_table_has_every_cell_and_the_baselines(trained, learn_store):
    _, idx, res, _ = trained
    te = read_samples(learn_store, "skirt", idx.test)
    b = Baselines(res.bank["hog"].astype(np.float32), res.bank["p_unit"], res.bank["m"], res.baseline)
    r = evaluate(res.model, te, b)
    assert r["n"] == len(idx.test)
    for part in ("sketch", "sketch_augmented", "params"):
        assert set(r[part]) == set(MX.KEYS)
        assert all(np.isfinite(v) and v >= 0 for v in r[part].values())
    assert set(r["baselines"]["nearest_neighbour"]["sketch"]) == set(MX.KEYS)
    assert set(r["baselines"]["direct_s2m"]["sketch"]) == {"mesh_pca_pct", "mesh_vert_pct", "mesh_vert_mm"}
    # the nearest neighbour of a training sketch is that sample itself: zero error on train
    tr = read_samples(learn_store, "skirt", idx.train[:6])
    nn = evaluate(res.model, tr, b)["baselines"]["nearest_neighbour"]["sketch"]
    assert nn["mesh_vert_mm"] < 1.0 and nn["garment_params_pct"] < 1e-3


def test_closed_form_references_and_a_model_started_at_them(learn_store):
    """The mean, ridge_hog and ridge_params rows on the synthetic store, and a model started
    at the closed-form solution (init: ridge) that ends no worse than it began and stays
    within reach of the references it started from."""
    cfg = small_cfg(learn_store, epochs=30, patience=10, lr=3e-4, loss_weights=(1, 1, 1, 1), early_stop_on="loss",
                    style_epochs=0, model=ModelConfig(s2l_width=64, n_pca=20, sketch_pca=48, s2l_dropout=0.3,
                                                      linear_path=True, init="ridge"))
    idx = index_store(learn_store, "skirt", val_fraction=0.2, seed=cfg.seed)
    res, _ = train_local(idx, cfg)
    assert res.start is not None and np.isfinite(res.start["val_loss"])
    best_val = min([h["val_loss"] for h in res.history] + [res.start["val_loss"]])
    kept = res.start["val_loss"] if res.best_epoch == 0 else res.history[res.best_epoch - 1]["val_loss"]
    assert kept == pytest.approx(best_val)  # the start is a candidate: training never ends worse
    b = Baselines(res.bank["hog"].astype(np.float32), res.bank["p_unit"], res.bank["m"], res.baseline)
    te = read_samples(learn_store, "skirt", idx.part("val"))
    r = evaluate(res.model, te, b)
    for name in ("mean", "ridge_hog"):
        assert set(r["baselines"][name]["sketch"]) == set(MX.KEYS)
    assert set(r["baselines"]["ridge_params"]["params"]) == {"mesh_pca_pct", "mesh_vert_pct", "mesh_vert_mm"}
    mean, ridge = r["baselines"]["mean"]["sketch"], r["baselines"]["ridge_hog"]["sketch"]
    # the synthetic drapes are a smooth function of the parameters: the references learn it
    assert ridge["mesh_vert_pct"] < 0.8 * mean["mesh_vert_pct"]
    assert r["baselines"]["ridge_params"]["params"]["mesh_vert_pct"] < 0.5 * mean["mesh_vert_pct"]
    # the model began at them (up to the shared K-dim code and one penalty for P and M)
    assert r["sketch"]["mesh_vert_pct"] < 1.25 * ridge["mesh_vert_pct"]
    assert r["params"]["mesh_vert_pct"] < 1.25 * r["baselines"]["ridge_params"]["params"]["mesh_vert_pct"] + 0.05
    with pytest.raises(GarmentError, match="init: ridge needs linear_path"):
        ModelConfig(init="ridge", sketch_pca=16)


class _Recorder(Context):
    def __init__(self, stop_after: int | None = None):
        self.states, self.stop_after = {}, stop_after

    def report(self, metrics, make_state):
        self.states[int(metrics["epoch"])] = make_state()

    def log(self, line):
        pass


def test_resume_from_a_checkpoint_continues_the_epoch_count_and_matches(learn_store):
    cfg = small_cfg(learn_store, epochs=6, style_epochs=0)
    idx = index_store(learn_store, "skirt", val_fraction=cfg.val_fraction, seed=cfg.seed)
    prep = prepare_type(idx, cfg)
    tr = read_samples(learn_store, "skirt", idx.train)
    va = read_samples(learn_store, "skirt", idx.val)
    rec = _Recorder()
    whole = fit(new_model(prep, cfg), tr, va, cfg, rec)
    state = rec.states[3]  # as if the run had stopped after epoch 3
    resumed = fit(new_model(prep, cfg), tr, va, cfg, _Recorder(), resume=state)
    assert [h["epoch"] for h in resumed.history] == [1, 2, 3, 4, 5, 6]
    assert resumed.history[3]["train_loss"] == pytest.approx(whole.history[3]["train_loss"], rel=1e-6)
    for k, v in whole.model.net.state_dict().items():
        assert torch.allclose(v, resumed.model.net.state_dict()[k], atol=1e-6), k


def test_early_stopping_keeps_the_best_validation_epoch(learn_store):
    cfg = small_cfg(learn_store, epochs=60, patience=3, lr=0.01, style_epochs=0, baseline=False)
    idx = index_store(learn_store, "skirt", val_fraction=0.2, seed=cfg.seed)
    res, _ = train_local(idx, cfg.replace(val_fraction=0.2))
    vals = [h["val_m_from_s"] for h in res.history]
    assert res.stopped_early and len(vals) < 60
    assert res.best_epoch == 1 + int(np.argmin(vals))
    assert len(vals) - res.best_epoch == 3


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize("data, match", [
    ({"epochs": 0}, "epochs"),
    ({"epochs": "ten"}, "epochs"),
    ({"lr": -1}, "lr"),
    ({"lr": float("nan")}, "lr"),
    ({"garment_types": ["dress"]}, "garment_types"),
    ({"loss_weights": [1, 2]}, "loss_weights"),
    ({"loss_weights": [0, 0, 0, 0]}, "loss_weights"),
    ({"model": {"feature": "densenet"}}, "feature"),
    ({"model": {"latent": 3}}, "unknown model setting"),
    ({"model": {"norm": "group"}}, "norm"),
    ({"lr_schedule": "warm"}, "lr_schedule"),
    ({"early_stop_on": "p"}, "early_stop_on"),
    ({"workers": 0}, "workers"),
    ({"use_gpu": "yes"}, "use_gpu"),
    ({"epoch": 3}, "unknown train config field"),
    ([1, 2], "mapping"),
])
def test_bad_train_configs_are_clear_errors(data, match):
    with pytest.raises(GarmentError, match=match):
        from_dict(data)


def test_bad_config_files(tmp_path):
    (tmp_path / "empty.yaml").write_text("")
    (tmp_path / "list.yaml").write_text("- a\n- b\n")
    (tmp_path / "broken.yaml").write_text("store: [unclosed\n")
    (tmp_path / "binary.json").write_bytes(b"\xff\xfe\x00garbage")
    for name, match in (("empty.yaml", "empty"), ("list.yaml", "mapping"), ("broken.yaml", "not valid YAML"),
                        ("binary.json", "UTF-8"), ("missing.yaml", "no such file")):
        with pytest.raises(GarmentError, match=match):
            load_config(tmp_path / name)
    assert load_config(REPO_DEFAULT).model.feature in ("hog", "cnn")


def test_data_errors_name_the_problem(learn_store, failed_store, tmp_path):
    with pytest.raises(GarmentError, match="no dataset store"):
        index_store(str(tmp_path / "nope.zarr"), "skirt")
    with pytest.raises(GarmentError, match="has no 'shirt' samples; it has kimono, skirt"):
        index_store(learn_store, "shirt")
    with pytest.raises(GarmentError, match="no ok skirt samples.*3 failed"):
        index_store(failed_store, "skirt")

