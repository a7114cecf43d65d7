"""The style objective of retargeting as a function of the design, with its gradient: u (n, p) in
[0, 1] (unit P) -> the style embedding of the design, by the Siamese network on the predicted
drape, a closed-form map (:mod:`.stylemap`) of the predicted mesh or of P, or two of them side
by side. A reference path on torch autograd and a fast numpy one with a hand-written backward
pass (:mod:`.retarget` picks). Pure numpy + torch.
"""

from __future__ import annotations

import copy

import numpy as np

from .model import GarmentModel

def _split(seq):
    """A mapping built by :func:`~.networks.mlp`: (its blocks, its parallel plain Linear or None)."""
    if hasattr(seq, "blocks") and hasattr(seq, "linear"):
        return seq.blocks, seq.linear
    return seq, None


class _TorchPath:
    """u (n, p) in [0, 1] -> the style embedding of the design, on float64 eval-mode copies of
    the model's networks whose weights carry no gradient: 𝒢(f_L2M(f_P2L(u))) ("siamese"), the mesh
    map of f_L2M(f_P2L(u)) ("mesh") or the params map of u ("params"). The gradient is taken
    w.r.t. the garment part of u only (torch autograd). The reference path, for any block structure."""

    def __init__(self, model: GarmentModel, metric: str = "siamese"):
        import torch

        self.torch = torch
        nets = [] if metric == "params" else [model.net.p2l, model.net.l2m]
        if metric == "siamese":
            nets.append(model.net.style)
        parts = [copy.deepcopy(m).double().eval() for m in nets]
        if metric != "siamese":
            sm = model.style_maps[metric]
            lin = torch.nn.Linear(sm.proj.shape[0], sm.proj.shape[1]).double()
            with torch.no_grad():
                lin.weight.copy_(torch.as_tensor(sm.proj.T))
                lin.bias.copy_(torch.as_tensor(-sm.x_mean @ sm.proj))
            parts.append(lin)
        for m in parts:
            for w in m.parameters():
                w.requires_grad_(False)
        self.parts = parts

    def _forward(self, u):
        for m in self.parts:
            u = m(u)
        return u

    def embed(self, u: np.ndarray) -> np.ndarray:
        torch = self.torch
        with torch.no_grad():
            return self._forward(torch.as_tensor(np.atleast_2d(u), dtype=torch.float64)).numpy()

    def loss_grad(self, u: np.ndarray, gs: slice, s0: np.ndarray) -> tuple[float, np.ndarray]:
        """Squared style distance of u (p,) to s0 (style_dim,) and its gradient w.r.t. u[gs]."""
        torch = self.torch
        base = torch.as_tensor(u[None], dtype=torch.float64)
        with torch.enable_grad():
            xg = base[:, gs].clone().requires_grad_(True)
            full = torch.cat([base[:, :gs.start], xg, base[:, gs.stop:]], 1)
            loss = ((self._forward(full) - torch.as_tensor(s0[None], dtype=torch.float64)) ** 2).sum()
            (grad,) = torch.autograd.grad(loss, xg)
        return float(loss.detach()), grad.numpy()[0].copy()


class _NumpyPath:
    """The same function and gradient with numpy float64 and a hand-written backward pass,
    for the mappings :func:`~garment_ops.learn.model.mlp` builds without LayerNorm (Linear,
    ReLU, eval-mode BatchNorm as an affine map, Dropout as identity, skip connections, the
    parallel linear path) and the closed-form maps (one affine layer). At one body per call
    torch's per-layer overhead dominates: this is ~10x faster. :meth:`compile` returns None
    for any other structure (the torch path is used then)."""

    def __init__(self, stages: list):
        self.stages = stages
        """Per mapping: (blocks, linear): blocks a list of (W (out, in), b (out,), relu, scale (out,)
        or None, shift (out,) or None, skip); linear (W, b) of the parallel linear path or None."""

    @staticmethod
    def _layers(seq) -> list | None:
        import torch.nn as nn

        layers = []
        for block in seq:
            lin, post = getattr(block, "linear", None), getattr(block, "post", None)
            if not isinstance(lin, nn.Linear) or not isinstance(post, nn.Sequential):
                return None
            W = lin.weight.detach().double().numpy().copy()
            bias = lin.bias.detach().double().numpy().copy()
            relu, scale, shift = False, None, None
            for i, mod in enumerate(post):
                if isinstance(mod, nn.ReLU) and i == 0:
                    relu = True
                elif isinstance(mod, nn.BatchNorm1d) and relu and scale is None and mod.track_running_stats:
                    var = mod.running_var.detach().double().numpy()
                    mean = mod.running_mean.detach().double().numpy()
                    g = mod.weight.detach().double().numpy() if mod.affine else np.ones_like(var)
                    beta = mod.bias.detach().double().numpy() if mod.affine else np.zeros_like(var)
                    scale = g / np.sqrt(var + mod.eps)
                    shift = beta - mean * scale
                elif isinstance(mod, nn.Dropout):
                    continue
                else:
                    return None
            layers.append((W, bias, relu, scale, shift, bool(block.skip)))
        return layers

    @classmethod
    def compile(cls, model: GarmentModel, metric: str = "siamese") -> "_NumpyPath | None":
        nets = [] if metric == "params" else [model.net.p2l, model.net.l2m]
        if metric == "siamese":
            nets.append(model.net.style)
        stages = []
        for seq in nets:
            blocks, lin = _split(seq)
            layers = cls._layers(blocks)
            if layers is None:
                return None
            stages.append((layers, None if lin is None else
                           (lin.weight.detach().double().numpy().copy(), lin.bias.detach().double().numpy().copy())))
        if metric != "siamese":
            sm = model.style_maps[metric]
            stages.append(([(sm.proj.T.copy(), -sm.x_mean @ sm.proj, False, None, None, False)], None))
        return cls(stages)

    def _forward(self, x: np.ndarray, keep: bool):
        tape = []
        for layers, lin in self.stages:
            x_in = x
            for W, b, relu, scale, shift, skip in layers:
                z = x @ W.T + b
                mask = z > 0 if relu else None
                y = z * mask if relu else z
                if scale is not None:
                    y = y * scale + shift
                tape.append(mask)
                x = x + y if skip else y
            if lin is not None:
                x = x + x_in @ lin[0].T + lin[1]
        return x, (tape if keep else None)

    def embed(self, u: np.ndarray) -> np.ndarray:
        return self._forward(np.atleast_2d(np.asarray(u, np.float64)), False)[0]

    def loss_grad(self, u: np.ndarray, gs: slice, s0: np.ndarray) -> tuple[float, np.ndarray]:
        out, tape = self._forward(np.asarray(u, np.float64)[None], True)
        r = out - s0[None]
        g = 2.0 * r
        t = len(tape)
        for layers, lin in reversed(self.stages):
            g_out = g
            for (W, _, relu, scale, _, skip) in reversed(layers):
                t -= 1
                gy = g * scale if scale is not None else g
                if relu:
                    gy = gy * tape[t]
                gx = gy @ W
                g = g + gx if skip else gx
            if lin is not None:
                g = g + g_out @ lin[0]
        return float((r * r).sum()), g[0, gs].copy()


class _Both:
    """Two objective paths side by side: the embedding is their concatenation, so squared
    distances (and their gradients) add."""

    def __init__(self, parts: list):
        self.parts = parts
        self.widths: list[int] = []

    def embed(self, u: np.ndarray) -> np.ndarray:
        es = [p.embed(u) for p in self.parts]
        self.widths = [e.shape[1] for e in es]
        return np.concatenate(es, 1)

    def loss_grad(self, u: np.ndarray, gs: slice, s0: np.ndarray) -> tuple[float, np.ndarray]:
        if not self.widths:
            self.embed(u)
        loss, grad, at = 0.0, 0.0, 0
        for p, w in zip(self.parts, self.widths):
            lo, g = p.loss_grad(u, gs, s0[at:at + w])
            loss, grad, at = loss + lo, grad + g, at + w
        return loss, grad
