"""The networks of the shared shape space (torch, built on first use).

The linear blocks of f_S2L, f_P2L, f_L2M, f_L2P and the Siamese style network (:func:`mlp`,
optionally with a linear path), the CNN sketch encoder, the sketch features the encoder
sees (raw HOG, its whitened PCA or the CNN's, :class:`_SketchEncoder`), and the torch
module of one type (:func:`_build_module`) with its direct S -> M baseline. Widths follow
:class:`~garment_ops.learn.model.ModelConfig`. torch is imported inside the functions, so
importing this module costs nothing.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .model import ModelConfig

__all__ = ["direct_s2m", "feature_dim", "fit_sketch_pca", "mlp", "sketch_cnn"]


def _torch():
    import torch

    return torch


def mlp(widths: Sequence[int], dropout: float = 0.0, norm: str = "batch", residual: bool = False,
        linear_path: bool = False):
    """Linear blocks (Linear -> ReLU -> norm) from widths[0] to widths[-1]; the last layer
    is a plain Linear. ``len(widths) - 1`` blocks in all. ``norm``: "batch" (the paper's
    BatchNorm), "layer" or "none"; ``residual``: a block whose input and output widths
    agree adds its input to its output; ``linear_path``: a plain Linear from the first
    width to the last is added to the blocks' output."""
    torch = _torch()
    nn = torch.nn

    class Block(nn.Module):
        def __init__(self, n_in: int, n_out: int, last: bool):
            super().__init__()
            self.linear = nn.Linear(n_in, n_out)
            self.skip = residual and not last and n_in == n_out
            post: list = []
            if not last:
                post.append(nn.ReLU())
                if norm == "batch":
                    post.append(nn.BatchNorm1d(n_out))
                elif norm == "layer":
                    post.append(nn.LayerNorm(n_out))
                if dropout > 0:
                    post.append(nn.Dropout(dropout))
            self.post = nn.Sequential(*post)

        def forward(self, x):
            y = self.post(self.linear(x))
            return x + y if self.skip else y

    blocks = nn.Sequential(*[Block(widths[i], widths[i + 1], i == len(widths) - 2) for i in range(len(widths) - 1)])
    if not linear_path:
        return blocks

    class WithLinear(nn.Module):
        def __init__(self):
            super().__init__()
            self.blocks = blocks
            self.linear = nn.Linear(widths[0], widths[-1])

        def forward(self, x):
            return self.blocks(x) + self.linear(x)

    return WithLinear()


def sketch_cnn(channels: Sequence[int]):
    """Five stride-2 convolutions (BatchNorm, ReLU) on a (1, 112, 112) ink image -> (c5 * 4 * 4) features."""
    nn = _torch().nn
    layers: list = []
    c_in = 1
    for i, c in enumerate(channels):
        k = 5 if i == 0 else 3
        layers += [nn.Conv2d(c_in, c, k, stride=2, padding=k // 2, bias=False), nn.BatchNorm2d(c), nn.ReLU()]
        c_in = c
    layers += [nn.AdaptiveAvgPool2d(4), nn.Flatten()]
    return nn.Sequential(*layers)


def s2l_widths(in_dim: int, cfg: ModelConfig) -> list[int]:
    """f_S2L: 10 blocks; six at s2l_width, then 1000 (capped by the width), 500, 200, K (as the paper)."""
    w = cfg.s2l_width
    return [in_dim] + [w] * 6 + [min(1000, w), min(500, w), 200, cfg.latent_dim]


def p2l_widths(p: int, cfg: ModelConfig) -> list[int]:
    """f_P2L: 6 blocks; the first keeps p, then K."""
    return [p, p] + [cfg.latent_dim] * 5


def l2m_widths(k: int, cfg: ModelConfig) -> list[int]:
    """f_L2M: 6 blocks; 100, 100, then k (the paper's 200)."""
    return [cfg.latent_dim, 100, 100] + [k] * 4


def l2p_widths(p: int, cfg: ModelConfig) -> list[int]:
    """f_L2P: 6 blocks; five keep K, the last gives p."""
    return [cfg.latent_dim] * 6 + [p]


def style_widths(k: int, cfg: ModelConfig) -> list[int]:
    """Siamese 𝒢: 6 blocks from the k PCA coefficients; five keep k, the last gives style_dim."""
    return [k] * 6 + [cfg.style_dim]


def feature_dim(cfg: ModelConfig, sketch_px: int = 224) -> int:
    """Width of what f_S2L takes: the HOG (or its PCA) or the CNN's features."""
    if cfg.feature == "hog" and cfg.sketch_pca:
        return cfg.sketch_pca
    if cfg.feature == "hog":
        cells = sketch_px // 16
        return (cells - 1) ** 2 * 4 * 9
    return cfg.cnn_channels[-1] * 16


class _SketchEncoder:
    """Mixin: the sketch features f_S2L sees (CNN, raw HOG, or the HOG's whitened PCA held
    in the buffers ``hog_mean`` (6084,) and ``hog_proj`` (6084, d), fitted by training)."""

    def _init_features(self, cfg: ModelConfig, sketch_px: int) -> None:
        torch = _torch()
        self.cnn = sketch_cnn(cfg.cnn_channels) if cfg.feature == "cnn" else None
        if cfg.feature == "hog" and cfg.sketch_pca:
            raw = ((sketch_px // 16) - 1) ** 2 * 36
            self.register_buffer("hog_mean", torch.zeros(raw))
            self.register_buffer("hog_proj", torch.zeros(raw, cfg.sketch_pca))
        else:
            self.hog_mean = self.hog_proj = None

    def features(self, x):
        if self.cnn is not None:
            return self.cnn(x)
        if self.hog_proj is not None:
            return (x - self.hog_mean) @ self.hog_proj
        return x


def fit_sketch_pca(hog: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, 6084) training HOG -> (mean (6084,), whitening projection (6084, d)) float32: the
    first ``d`` principal directions scaled so each projected feature has unit variance
    (directions beyond the data's rank project to 0)."""
    h = np.asarray(hog, np.float64)
    mean = h.mean(0)
    _, sv, vt = np.linalg.svd(h - mean, full_matrices=False)
    d_eff = min(int(d), len(sv))
    std = sv[:d_eff] / math.sqrt(max(len(h) - 1, 1))
    proj = np.zeros((h.shape[1], int(d)))
    keep = std > 1e-8 * max(float(std[0]) if d_eff else 1.0, 1e-30)
    proj[:, :d_eff][:, keep] = (vt[:d_eff][keep] / std[keep, None]).T
    return mean.astype(np.float32), proj.astype(np.float32)


def _build_module(cfg: ModelConfig, p: int, k: int, sketch_px: int):
    """The torch module of one type: networks plus the PCA/template buffers."""
    torch = _torch()
    nn = torch.nn

    class ShapeSpaceNet(nn.Module, _SketchEncoder):
        def __init__(self):
            super().__init__()
            self._init_features(cfg, sketch_px)
            self.s2l = mlp(s2l_widths(feature_dim(cfg, sketch_px), cfg), cfg.s2l_drop, cfg.norm, cfg.residual, cfg.linear_path)
            self.p2l = mlp(p2l_widths(p, cfg), cfg.dropout, cfg.norm, cfg.residual, cfg.linear_path)
            self.l2m = mlp(l2m_widths(k, cfg), cfg.dropout, cfg.norm, cfg.residual, cfg.linear_path)
            self.l2p = mlp(l2p_widths(p, cfg), cfg.dropout, cfg.norm, cfg.residual, cfg.linear_path)
            self.style = mlp(style_widths(k, cfg), 0.0, cfg.norm, cfg.residual)

        def sketch_latent(self, x):
            return self.s2l(self.features(x))

        def forward(self, x, p_unit):
            """Returns (P from S, M from S, M from P, P from P), the four terms of the joint loss."""
            ls, lp = self.sketch_latent(x), self.p2l(p_unit)
            z = torch.cat([ls, lp])
            pp, mm = self.l2p(z), self.l2m(z)
            n = ls.shape[0]
            return pp[:n], mm[:n], mm[n:], pp[n:]

    return ShapeSpaceNet()


def direct_s2m(cfg: ModelConfig, k: int, sketch_px: int = 224):
    """The baseline: a direct S -> M network (same encoder and decoder shapes, no joint terms)."""
    torch = _torch()
    nn = torch.nn

    class DirectS2M(nn.Module, _SketchEncoder):
        def __init__(self):
            super().__init__()
            self._init_features(cfg, sketch_px)
            self.s2l = mlp(s2l_widths(feature_dim(cfg, sketch_px), cfg), cfg.s2l_drop, cfg.norm, cfg.residual, cfg.linear_path)
            self.l2m = mlp(l2m_widths(k, cfg), cfg.dropout, cfg.norm, cfg.residual, cfg.linear_path)

        def forward(self, x):
            return self.l2m(self.s2l(self.features(x)))

    return DirectS2M()
