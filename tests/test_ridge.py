"""The closed-form references of ``garment evaluate``: ridge regression and its
cross-validated penalty (garment_ops.learn.ridge), and the sketch-PCA encoder option."""

import numpy as np
import pytest

from garment_ops.errors import GarmentError
from garment_ops.learn.model import ModelConfig, fit_sketch_pca
from garment_ops.learn.ridge import fit_ridge, fit_ridge_cv


def _linear(n, d, o, noise, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, d))
    w = rng.normal(size=(d, o))
    return x, x @ w + 0.3 + noise * rng.normal(size=(n, o)), w


def test_ridge_recovers_a_linear_map_in_primal_and_dual():
    x, y, w = _linear(200, 12, 3, 0.0)
    r = fit_ridge(x, y, 1e-9)
    assert np.abs(r.W - w).max() < 1e-6
    assert np.abs(r.predict(x[:5]) - y[:5]).max() < 1e-6
    # more features than samples: the dual solve equals the primal one
    xw, yw, _ = _linear(30, 80, 2, 0.1, seed=1)
    a = 0.7
    primal = np.linalg.solve((xw - xw.mean(0)).T @ (xw - xw.mean(0)) + a * np.eye(80),
                             (xw - xw.mean(0)).T @ (yw - yw.mean(0)))
    assert np.abs(fit_ridge(xw, yw, a).W - primal).max() < 1e-8


def test_cross_validation_picks_little_penalty_for_signal_and_much_for_noise():
    xa, ya, _ = _linear(180, 10, 2, 0.01)
    x, y, xt, yt = xa[:120], ya[:120], xa[120:], ya[120:]
    signal = fit_ridge_cv(x, y)
    noise = fit_ridge_cv(x, np.random.default_rng(5).normal(size=(120, 2)))
    assert signal.alpha < noise.alpha / 100
    # on pure noise the prediction is close to the mean (what the mean predictor gives)
    assert np.abs(noise.predict(x) - noise.y_mean).max() < 0.5
    # and it beats the mean predictor on held-out signal
    assert np.mean((signal.predict(xt) - yt) ** 2) < 0.01 * np.mean((yt - yt.mean(0)) ** 2)


def test_bad_ridge_inputs_are_one_clear_error():
    with pytest.raises(GarmentError, match="ridge needs"):
        fit_ridge(np.zeros((1, 3)), np.zeros((1, 2)), 1.0)
    with pytest.raises(GarmentError, match="ridge needs"):
        fit_ridge(np.zeros((5, 3)), np.zeros((4, 2)), 1.0)


def test_sketch_pca_whitens_and_is_validated():
    rng = np.random.default_rng(0)
    h = rng.normal(size=(40, 6)) @ rng.normal(size=(6, 100))  # rank 6 in 100-d
    mean, proj = fit_sketch_pca(h, 10)
    z = (h - mean) @ proj
    assert np.allclose(z[:, :6].std(0, ddof=1), 1.0, atol=1e-4)
    assert np.abs(z[:, 6:]).max() < 1e-6  # beyond the data's rank: 0
    with pytest.raises(GarmentError, match="sketch_pca applies to the hog"):
        ModelConfig(feature="cnn", sketch_pca=16)
    with pytest.raises(GarmentError, match="sketch_pca must be"):
        ModelConfig(sketch_pca=-1)
    with pytest.raises(GarmentError, match="linear_path must be"):
        ModelConfig(linear_path="yes")
