"""The trained networks as plain numpy for one query at a time.

A query runs a few tiny MLPs (24 to 384 wide) on one row: torch's per-module dispatch
costs ~2 ms of CPU there, the arithmetic ~0.1 ms. :func:`freeze` turns an eval-mode
module made of :func:`~garment_ops.learn.networks.mlp` pieces (Linear, ReLU, Dropout,
BatchNorm1d, LayerNorm, residual blocks, the linear path) into a numpy function with the
same weights; anything else raises :class:`NotFreezable` and the caller keeps torch.
The results are torch's to float32 rounding (tests/test_learn.py holds them to it).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["NotFreezable", "freeze", "tensors_of", "weights_version"]

Fn = Callable[[np.ndarray], np.ndarray]


class NotFreezable(Exception):
    """The module holds a layer that :func:`freeze` does not translate."""


def tensors_of(module) -> list:
    """Every parameter and buffer of ``module`` (walking the module tree costs ~1 ms: hold
    the list and pass it to :func:`weights_version`)."""
    return [*module.parameters(), *module.buffers()]


def weights_version(tensors: list) -> tuple[int, ...]:
    """A key that changes whenever any of ``tensors`` is written in place (an optimiser
    step, ``load_state_dict``): torch's per-tensor version counters."""
    return tuple(t._version for t in tensors)


def freeze(module) -> Fn:
    """(n, d_in) float32 -> (n, d_out) float32, the eval-mode forward of ``module``."""
    import torch.nn as nn

    def arr(t) -> np.ndarray:
        return t.detach().cpu().numpy().astype(np.float32)

    if isinstance(module, nn.Sequential):
        fns = [freeze(m) for m in module]
        fns = [f for f in fns if f is not _identity]

        def seq(x):
            for f in fns:
                x = f(x)
            return x

        return seq if fns else _identity
    if isinstance(module, nn.Linear):
        w = np.ascontiguousarray(arr(module.weight).T)
        b = arr(module.bias) if module.bias is not None else np.zeros(w.shape[1], np.float32)
        return lambda x: x @ w + b
    if isinstance(module, nn.ReLU):
        return lambda x: np.maximum(x, np.float32(0))
    if isinstance(module, nn.Dropout):
        return _identity
    if isinstance(module, nn.BatchNorm1d) and module.track_running_stats:
        scale = arr(module.weight) / np.sqrt(arr(module.running_var) + np.float32(module.eps))
        shift = arr(module.bias) - arr(module.running_mean) * scale
        return lambda x: x * scale + shift
    if isinstance(module, nn.LayerNorm) and len(module.normalized_shape) == 1:
        g, b, eps = arr(module.weight), arr(module.bias), np.float32(module.eps)

        def layer_norm(x):
            mu = x.mean(axis=-1, keepdims=True)
            var = ((x - mu) ** 2).mean(axis=-1, keepdims=True)
            return (x - mu) / np.sqrt(var + eps) * g + b

        return layer_norm
    names = {n for n, _ in module.named_children()}
    if names == {"linear", "post"} and hasattr(module, "skip"):  # mlp's Block
        lin, post, skip = freeze(module.linear), freeze(module.post), bool(module.skip)
        return (lambda x: x + post(lin(x))) if skip else (lambda x: post(lin(x)))
    if names == {"blocks", "linear"}:  # mlp's linear path
        blocks, lin = freeze(module.blocks), freeze(module.linear)
        return lambda x: blocks(x) + lin(x)
    raise NotFreezable(type(module).__name__)


def _identity(x: np.ndarray) -> np.ndarray:
    return x
