"""A closed-form start for the joint model: every mapping begins at the best linear one.

A few hundred drapes per type do not pin down a network trained from random weights: it
overfitted and lost to a linear ridge regression on the same features in every type. With
``ModelConfig(init="ridge")`` (which needs ``linear_path``) training starts instead from the
closed-form solution, and the blocks only learn what it misses:

- the latent code is the first K principal directions of the targets [P, M] (each part
  weighted as its loss term weighs it), scaled to unit mean variance: ``l2p``'s and
  ``l2m``'s linear paths decode it exactly (up to the truncation to K);
- ``p2l``'s linear path is the ridge map from P to that code, ``s2l``'s the ridge map from
  the sketch features to it, over every view (clean and augmented), with the penalty of
  a ridge on the raw HOG restricted to the encoder's PCA subspace, chosen by 5-fold
  cross-validation (:func:`garment_ops.learn.ridge.fit_ridge_cv`);
- the last layer of every block stack starts at zero, so the model's first prediction is
  the linear one.

Pure numpy; :func:`apply_warm_start` copies the result into the torch modules.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from garment_ops.errors import GarmentError

from .ridge import fit_ridge_cv

__all__ = ["WarmStart", "apply_warm_start", "warm_start"]


@dataclass(frozen=True)
class WarmStart:
    """Linear maps y = x @ W + b (W (in, out)) for the four mappings' linear paths."""

    s2l: tuple[np.ndarray, np.ndarray]
    p2l: tuple[np.ndarray, np.ndarray]
    l2p: tuple[np.ndarray, np.ndarray]
    l2m: tuple[np.ndarray, np.ndarray]
    explained: float
    """Share of the weighted target variance the K-dim code keeps."""
    alpha_s: float
    alpha_p: float


def warm_start(feat: np.ndarray, feat_scale: np.ndarray, p: np.ndarray, m: np.ndarray, k: int,
               weights: tuple[float, float] = (1.0, 1.0)) -> WarmStart:
    """The closed-form start.

    feat: (n, A, d) sketch features the encoder sees (the whitened HOG PCA), every view;
    feat_scale: (d,) each feature's standard deviation before whitening (0 beyond the
    data's rank); p: (n, q) parameters in [0, 1]; m: (n, c) scaled PCA coefficients;
    k: latent width; weights: the loss weights of the P and the M terms.
    """
    feat, p, m = np.asarray(feat, np.float64), np.asarray(p, np.float64), np.asarray(m, np.float64)
    n, a, d = feat.shape
    if n < 3 or len(p) != n or len(m) != n:
        raise GarmentError(f"the closed-form start needs >= 3 samples with P and M, got {n}, {len(p)}, {len(m)}")
    q, c = p.shape[1], m.shape[1]
    # the weighted targets: the sum of the two MSE terms is their squared distance
    wp, wm = np.sqrt(weights[0] / q), np.sqrt(weights[1] / c)
    y = np.concatenate([p * wp, m * wm], axis=1)
    y_mean = y.mean(0)
    _, sv, vt = np.linalg.svd(y - y_mean, full_matrices=False)
    kk = min(int(k), len(sv))
    u = np.zeros((y.shape[1], int(k)))
    u[:, :kk] = vt[:kk].T
    code = (y - y_mean) @ u
    scale = float(np.sqrt(np.mean(code[:, :kk].var(0)))) or 1.0
    code /= scale
    explained = float(np.sum(sv[:kk] ** 2) / max(np.sum(sv ** 2), 1e-30))
    # decoders: y = y_mean + code * scale @ u.T, unweighted per part
    dec = scale * u.T  # (k, q + c)
    l2p = (dec[:, :q] / wp, y_mean[:q] / wp)
    l2m = (dec[:, q:] / wm, y_mean[q:] / wm)
    rp = fit_ridge_cv(p, code)
    p2l = (rp.W, rp.y_mean - rp.x_mean @ rp.W)
    # sketch: raw-HOG ridge inside the PCA subspace = ridge on the un-whitened coordinates
    s = np.asarray(feat_scale, np.float64)
    u_feat = feat.reshape(n * a, d) * s
    rs = fit_ridge_cv(u_feat, np.repeat(code, a, axis=0), seed=1)
    w_feat = s[:, None] * rs.W
    s2l = (w_feat, rs.y_mean - rs.x_mean @ rs.W)
    return WarmStart(s2l, p2l, l2p, l2m, explained, rs.alpha, rp.alpha)


def apply_warm_start(net, ws: WarmStart) -> None:
    """Copy ``ws`` into ``net``'s linear paths and zero the last layer of each block stack
    (``net``: the ShapeSpaceNet, built with ``linear_path``)."""
    import torch

    with torch.no_grad():
        for name in ("s2l", "p2l", "l2p", "l2m"):
            mod = getattr(net, name)
            if not hasattr(mod, "linear") or not hasattr(mod, "blocks"):
                raise GarmentError("the closed-form start needs linear_path: true")
            w, b = getattr(ws, name)
            mod.linear.weight.copy_(torch.as_tensor(np.asarray(w).T, dtype=mod.linear.weight.dtype))
            mod.linear.bias.copy_(torch.as_tensor(np.asarray(b), dtype=mod.linear.bias.dtype))
            last = mod.blocks[-1].linear
            last.weight.zero_()
            last.bias.zero_()
