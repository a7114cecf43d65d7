"""The closed-form style maps (garment_ops.learn.stylemap) on real simulated drapes: a ridge map of
P onto the clean sketches' HOG correlates with HOG distances of validation pairs about as well as
with those of its training pairs (the Siamese network's training figure is 0.98 against 0.79-0.81 on
validation pairs for the shirt and kimono models of train-v2-body), and its distances are the
ridge's predicted HOG distances. Reads ../shared/datasets/train-v2.zarr (skipped without it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("zarr")

from garment_ops.learn.data import index_store, read_samples, type_group  # noqa: E402
from garment_ops.learn.features import hog_features  # noqa: E402
from garment_ops.learn.model import ParamSpace  # noqa: E402
from garment_ops.learn.ridge import fit_ridge_cv  # noqa: E402
from garment_ops.learn.stylemap import fit_style_map, load_style_maps, pair_correlation, save_style_maps  # noqa: E402

STORE = Path(__file__).resolve().parents[2] / "shared" / "datasets" / "train-v2.zarr"  # ../shared beside the repo
N_TRAIN = 120
"""Training drapes the test fits on (the first of the kimono train part; all 39 validation drapes are kept)."""


@pytest.fixture(scope="module")
def kimonos():
    """((p (120, 24), hog (120, 6084)), (p (39, 24), hog (39, 6084))): unit P and clean-sketch HOG of the
    first training and every validation kimono of train-v2.zarr (the training run's split)."""
    if not STORE.exists():
        pytest.skip(f"no prebuilt store at {STORE} (the shared datasets sit in ../shared beside the repo)")
    idx = index_store(str(STORE), "kimono", val_fraction=0.1, seed=0)
    _, grp = type_group(str(STORE), "kimono")
    space = ParamSpace.from_attrs(idx.attrs)
    out = []
    for rows in (idx.train[:N_TRAIN], idx.val):
        s = read_samples(str(STORE), "kimono", rows, sketches=False)
        clean = np.asarray(grp["sketches"].oindex[(np.asarray(rows), 0)])
        out.append((space.normalise(s.params, s.material, s.betas), hog_features(clean).astype(np.float64)))
    return out


def test_params_map_generalises_on_real_drapes(kimonos, tmp_path):
    (p, h), (vp, vh) = kimonos
    sm = fit_style_map("params", p, h, 7.0, vp, vh)
    tr, va = sm.figures["train_corr"], sm.figures["val_corr"]
    # measured: 0.938 train / 0.909 validation with 150 training drapes (0.935 / 0.923 with all 355)
    assert va >= 0.85 and va >= tr - 0.06, sm.figures
    # |e(x) - e(x')| * scale is the ridge's predicted HOG distance
    ridge = fit_ridge_cv(p, h)
    e, y = sm.embed(vp[:8]), ridge.predict(vp[:8])
    np.testing.assert_allclose(7.0 * np.linalg.norm(e[1:] - e[0], axis=1), np.linalg.norm(y[1:] - y[0], axis=1),
                               rtol=1e-6)
    assert pair_correlation(sm.embed(vp), vh) == pytest.approx(va, rel=1e-9)
    # a map cannot be driven to zero along a direction that changes the predicted sketch: the
    # embedding's rank is that of the ridge weights, and no direction of P is lost that moves the HOG
    assert sm.proj.shape == (p.shape[1], np.linalg.matrix_rank(ridge.W))
    save_style_maps({"params": sm}, tmp_path)
    back = load_style_maps(tmp_path)["params"]
    np.testing.assert_array_equal(back.proj, sm.proj)
    assert back.figures == pytest.approx(sm.figures) and load_style_maps(tmp_path / "none") == {}
