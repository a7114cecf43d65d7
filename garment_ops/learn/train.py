"""Training of one type's shared shape space: the joint loss, early stopping, the
Siamese style metric and the baselines, as one pure loop.

The loop runs in one process (tests, learning curves) or in every worker of a Ray
Train run (``workflows/train.py``): what differs is a :class:`Context` that says the
rank, reduces numbers across workers and reports each epoch (Ray Train checkpoints
there). Nothing here imports Ray or MLflow.

Joint loss (Wang et al. 2018, eq. 1), each term a mean squared error over the batch::

    w1 |P - f_L2P(f_S2L(S))|^2 + w2 |M - f_L2M(f_S2L(S))|^2 + w3 |M - f_L2M(f_P2L(P))|^2 + w4 |P - f_L2P(f_P2L(P))|^2

with P in [0, 1]^p and M the scaled PCA coefficients (see :class:`GarmentModel`). Each
epoch visits every training drape once, with one of its sketch views (clean or
augmented) drawn at random; the validation loss uses the clean views.
"""

from __future__ import annotations

import copy
import math
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from garment_ops.errors import GarmentError

from .config import TrainConfig
from .data import Samples, TypeIndex, read_samples
from .model import GarmentModel, MeshPCA, ParamSpace, Template, direct_s2m, fit_pca, fit_sketch_pca, hog_features, sketch_inputs

TERMS = ("p_from_s", "m_from_s", "m_from_p", "p_from_p")


# ---------------------------------------------------------------- what the driver prepares


@dataclass
class Prep:
    """Everything every worker of one type needs besides its shard: fitted on the
    training part of the train split only."""

    garment_type: str
    index: TypeIndex
    space: ParamSpace
    pca: MeshPCA
    template: Template
    sketch_px: int
    n_views: int


def prepare_type(index: TypeIndex, cfg: TrainConfig) -> Prep:
    """Fit the mesh PCA on the training part (train split minus validation) of ``index``."""
    if len(index.train) < 2:
        raise GarmentError(f"{index.garment_type}: {len(index.train)} training sample(s) in {index.url}; "
                           "a model needs at least 2 (build more samples)")
    tr = read_samples(index.url, index.garment_type, index.train, sketches=False, storage_options=cfg.storage_options)
    pca = fit_pca(tr.verts, cfg.model.n_pca)
    a = index.attrs
    tpl = Template(np.asarray(a["template_faces"], np.int64), np.asarray(a["template_uv"], np.float32))
    sk = a.get("sketches", {})
    return Prep(index.garment_type, index, ParamSpace.from_attrs(a), pca, tpl, int(sk.get("size", 224)),
                int(sk.get("count", 1)))


def new_model(prep: Prep, cfg: TrainConfig) -> GarmentModel:
    """A freshly initialised model (seeded by ``cfg.seed``)."""
    import torch

    torch.manual_seed(cfg.seed)
    meta = {"data": prep.index.identity(), "train_config": cfg.to_dict()}
    return GarmentModel(prep.garment_type, cfg.model, prep.space, prep.pca, prep.template, prep.sketch_px, meta)


# ---------------------------------------------------------------- the context of a worker


class Context:
    """One process: rank 0 of 1. Ray Train's workers use a subclass."""

    rank = 0
    world = 1
    device = "cpu"

    def all_sum(self, values: np.ndarray) -> np.ndarray:
        return np.asarray(values, np.float64)

    def all_gather(self, obj: Any) -> list:
        return [obj]

    def report(self, metrics: dict, make_state: Callable[[], dict] | None) -> None:
        """Called by every rank after each epoch; ``make_state`` builds a checkpoint (rank 0)."""

    def log(self, line: str) -> None:
        """Progress lines go to stderr (stdout stays for --json), from rank 0 only."""
        if self.rank == 0:
            print(line, file=sys.stderr, flush=True)

    def wrap(self, module):
        """A module for training (DDP across workers)."""
        return module


@dataclass
class FitResult:
    model: GarmentModel
    history: list = field(default_factory=list)
    """One dict per epoch: train and validation terms, lr, seconds."""
    best_epoch: int = 0
    epochs_run: int = 0
    stopped_early: bool = False
    baseline: Any = None
    """The direct S -> M network (eval mode), or None."""
    bank: dict | None = None
    """Nearest-neighbour retrieval bank: {"hog": (n, 6084) float16, "p_unit": (n, p), "m": (n, k)} of the train part."""
    style: dict = field(default_factory=dict)
    """Siamese metric figures (correlation with HOG distances on validation pairs, ...)."""
    seconds: float = 0.0
    start: dict | None = None
    grad_scales: dict | None = None
    """Each unweighted term's mean gradient norm on the trainable weights before training."""
    """With ``init: ridge``: the closed-form start's validation terms (what training had to beat)."""


# ---------------------------------------------------------------- data of one shard


@dataclass
class _Arrays:
    x: np.ndarray
    """(n, A, ...) sketch-encoder inputs of every view."""
    p: np.ndarray
    """(n, p) float32 in [0, 1]."""
    m: np.ndarray
    """(n, k) float32 scaled PCA coefficients."""
    hog_clean: np.ndarray
    """(n, 6084) float32 HOG of the clean view."""


def _arrays(model: GarmentModel, s: Samples) -> _Arrays:
    sk = s.sketches
    n, a = sk.shape[:2]
    flat = sk.reshape(n * a, *sk.shape[2:])
    x = sketch_inputs(model.config.feature, flat)
    x = x.reshape(n, a, *x.shape[1:])
    hog_clean = x[:, 0] if model.config.feature == "hog" else hog_features(sk[:, 0])
    p = model.space.normalise(s.params, s.material, s.betas).astype(np.float32)
    return _Arrays(x.astype(np.float32), p, model.m_target(s.verts), hog_clean.astype(np.float32))


def lr_at(cfg: TrainConfig, epoch: int) -> float:
    """The learning rate of 0-based ``epoch``."""
    if cfg.lr_schedule == "constant":
        return cfg.lr
    if cfg.lr_schedule == "step":
        f = 1.0 if epoch < 0.5 * cfg.epochs else (0.3 if epoch < 0.8 * cfg.epochs else 0.09)
        return cfg.lr * f
    t = epoch / max(1, cfg.epochs - 1)
    lo = cfg.lr * cfg.min_lr_fraction
    return lo + 0.5 * (cfg.lr - lo) * (1.0 + math.cos(math.pi * t))


# ---------------------------------------------------------------- the loop


def fit(model: GarmentModel, train: Samples, val: Samples, cfg: TrainConfig, ctx: Context | None = None,
        resume: dict | None = None) -> FitResult:
    """Train ``model`` on this worker's shard ``train`` (early stopping on ``val``), then
    the Siamese style metric and the nearest-neighbour bank. ``resume``: a checkpoint
    state from :func:`fit`'s reports; the epoch count continues from it."""
    import torch
    import torch.nn.functional as F

    ctx = ctx or Context()
    t_start = time.perf_counter()
    if train.sketches is None:
        raise GarmentError("training needs the samples' sketches")
    tr = _arrays(model, train)
    va = _arrays(model, val) if len(val) else None
    n_global = int(ctx.all_sum(np.array([len(tr.p)]))[0])
    if n_global < 2:
        raise GarmentError(f"{model.garment_type}: fewer than 2 training samples")
    per_rank = max(2, min(cfg.batch_size // ctx.world, max(2, len(tr.p))))
    steps = max(1, math.ceil(n_global / cfg.batch_size))
    w = torch.tensor(cfg.loss_weights, dtype=torch.float32)

    if model.net.hog_proj is not None and not resume:
        # the encoder's whitened HOG PCA, fitted on the whole train part (every shard's clean sketches)
        h_all = np.concatenate(ctx.all_gather(tr.hog_clean))
        mean, proj = fit_sketch_pca(h_all, model.config.sketch_pca)
        model.net.hog_mean.copy_(torch.as_tensor(mean))
        model.net.hog_proj.copy_(torch.as_tensor(proj))
    if model.config.init == "ridge" and not resume:
        _warm_start(model, tr, cfg, ctx)
    dev = torch.device(ctx.device)
    net = model.net.to(dev)
    baseline = direct_s2m(model.config, model.pca.k, model.sketch_px).to(dev) if cfg.baseline else None
    if baseline is not None and model.net.hog_proj is not None:
        baseline.hog_mean.copy_(net.hog_mean)
        baseline.hog_proj.copy_(net.hog_proj)
    joint = _Joint(net, baseline)
    trainable = ctx.wrap(joint)
    params = [p for n_, p in joint.named_parameters()]
    opt = torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay)

    start_epoch, history, bad = 0, [], 0
    best = {"val": math.inf, "epoch": -1, "net": None, "baseline_val": math.inf, "baseline": None}
    if resume:
        joint.load_state_dict(resume["joint"])
        opt.load_state_dict(resume["opt"])
        start_epoch, history, bad, best = int(resume["epoch"]) + 1, list(resume["history"]), int(resume["bad"]), dict(resume["best"])
        ctx.log(f"train {model.garment_type}: resumed after epoch {start_epoch} of {cfg.epochs}")

    start = None
    if model.config.init == "ridge" and not resume:
        # the closed-form start is a candidate too: training keeps it unless it does better
        v0 = _val_terms(joint, va, dev, ctx)
        if v0 is not None:
            wv0 = np.asarray(cfg.loss_weights)
            terms0 = dict(zip(TERMS, v0[:4]))
            mon0 = float((wv0 * v0[:4]).sum()) if cfg.early_stop_on == "loss" else float(terms0[cfg.early_stop_on])
            best.update(val=mon0, epoch=0, net=_copy_state(net))
            start = {"val_loss": float((wv0 * v0[:4]).sum()), **{f"val_{t}": float(v) for t, v in terms0.items()}}
            ctx.log(f"train {model.garment_type}: closed-form start, val loss {float((wv0 * v0[:4]).sum()):.4f} "
                    f"(m_from_s {terms0['m_from_s']:.4f}, m_from_p {terms0['m_from_p']:.4f})")
    grad_scales = None
    if not resume:
        grad_scales = _gradient_scales(trainable, [p_ for p_ in params if p_.requires_grad], tr, per_rank, dev, cfg)
        if grad_scales is not None:
            g = np.asarray([grad_scales[t] for t in TERMS])
            rule = (1.0 / np.maximum(g, 1e-12)) / np.mean(1.0 / np.maximum(g, 1e-12))
            ctx.log(f"train {model.garment_type}: mean gradient of each term "
                    + ", ".join(f"{t} {v:.3g}" for t, v in grad_scales.items())
                    + "; equal gradient scales need loss_weights " + str([round(float(x), 2) for x in rule]))
    stopped = False
    epoch = start_epoch - 1
    for epoch in range(start_epoch, cfg.epochs):
        t0 = time.perf_counter()
        lr = lr_at(cfg, epoch)
        for g in opt.param_groups:
            g["lr"] = lr
        rng = np.random.default_rng([cfg.seed, ctx.rank, epoch])
        order = np.concatenate([rng.permutation(len(tr.p)) for _ in range(math.ceil(steps * per_rank / len(tr.p)) + 1)])
        trainable.train()
        sums = np.zeros(len(TERMS) + 1)
        for s in range(steps):
            rows = order[s * per_rank:(s + 1) * per_rank]
            views = rng.integers(0, tr.x.shape[1], len(rows))
            x = torch.as_tensor(tr.x[rows, views]).to(dev)
            p = torch.as_tensor(tr.p[rows]).to(dev)
            m = torch.as_tensor(tr.m[rows]).to(dev)
            out = trainable(x, p)
            terms = torch.stack([F.mse_loss(out[0], p), F.mse_loss(out[1], m), F.mse_loss(out[2], m), F.mse_loss(out[3], p)])
            loss = (w * terms).sum()
            if cfg.latent_weight > 0:
                loss = loss + cfg.latent_weight * F.mse_loss(out[4], out[5].detach())
            if baseline is not None:
                b_loss = F.mse_loss(out[6], m)
                loss = loss + cfg.loss_weights[1] * b_loss
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sums[:4] += terms.detach().cpu().numpy()
            sums[4] += float(b_loss.detach()) if baseline is not None else 0.0
        if not np.isfinite(sums).all():
            raise GarmentError(f"{model.garment_type}: the loss became NaN at epoch {epoch + 1} (lower lr)")
        train_terms = ctx.all_sum(sums) / (steps * ctx.world)
        val_terms = _val_terms(joint, va, dev, ctx)
        wv = np.asarray(cfg.loss_weights)
        rec = {"epoch": epoch + 1, "lr": lr, "seconds": time.perf_counter() - t0,
               "train_loss": float((wv * train_terms[:4]).sum()),
               **{f"train_{t}": float(v) for t, v in zip(TERMS, train_terms[:4])}}
        if baseline is not None:
            rec["train_direct_s2m"] = float(train_terms[4])
        if val_terms is not None:
            rec["val_loss"] = float((wv * val_terms[:4]).sum())
            rec.update({f"val_{t}": float(v) for t, v in zip(TERMS, val_terms[:4])})
            if baseline is not None:
                rec["val_direct_s2m"] = float(val_terms[4])
        key = "loss" if cfg.early_stop_on == "loss" else cfg.early_stop_on
        monitor = rec.get(f"val_{key}", rec[f"train_{key}"])
        if monitor < best["val"]:
            best.update(val=monitor, epoch=epoch + 1, net=_copy_state(net))
            bad = 0
        else:
            bad += 1
        if baseline is not None:
            bmon = rec.get("val_direct_s2m", rec["train_direct_s2m"])
            if bmon < best["baseline_val"]:
                best.update(baseline_val=bmon, baseline=_copy_state(baseline))
        history.append(rec)
        stop = cfg.patience > 0 and bad >= cfg.patience and epoch + 1 < cfg.epochs
        ctx.report(rec, (lambda: copy.deepcopy({"joint": _copy_state(joint), "opt": opt.state_dict(), "epoch": epoch,
                                                "history": history, "bad": bad, "best": best}))
                   if ctx.rank == 0 else None)
        _progress(ctx, model.garment_type, cfg, rec, history, epoch, stop)
        if stop:
            stopped = True
            break

    if best["net"] is not None:
        net.load_state_dict(best["net"])
    if baseline is not None and best["baseline"] is not None:
        baseline.load_state_dict(best["baseline"])
    net.to("cpu").eval()
    if baseline is not None:
        baseline.to("cpu").eval()

    # the Siamese metric and the NN bank see the whole train part: gather the shards
    parts = ctx.all_gather((tr.m, tr.hog_clean, tr.p, None if va is None else (va.m, va.hog_clean, va.p)))
    m_all = np.concatenate([q[0] for q in parts])
    h_all = np.concatenate([q[1] for q in parts])
    p_all = np.concatenate([q[2] for q in parts])
    vparts = [q[3] for q in parts if q[3] is not None]
    style = {}
    if ctx.rank == 0 and cfg.style_epochs > 0:
        vm = np.concatenate([v[0] for v in vparts]) if vparts else None
        vh = np.concatenate([v[1] for v in vparts]) if vparts else None
        style = train_style(model, m_all, h_all, cfg, vm, vh, log=ctx.log)
    if ctx.rank == 0:
        style.update(_fit_style_maps(model, p_all, h_all, vparts, ctx))
    model.net.eval()
    bank = {"hog": h_all.astype(np.float16), "p_unit": p_all.astype(np.float32), "m": m_all.astype(np.float32)}
    return FitResult(model, history, int(best["epoch"]), len(history), stopped, baseline, bank, style,
                     time.perf_counter() - t_start, start, grad_scales)


class _Joint:  # replaced by a torch Module subclass on first use (keeps torch out of import time)
    def __new__(cls, net, baseline):
        import torch

        class Joint(torch.nn.Module):
            """The networks the joint loss trains (and the direct baseline beside them)."""

            def __init__(self, net, baseline):
                super().__init__()
                self.cnn, self.s2l, self.p2l, self.l2m, self.l2p = net.cnn, net.s2l, net.p2l, net.l2m, net.l2p
                self.baseline = baseline
                # the same (fixed) tensors as the net's, or None
                self.register_buffer("hog_mean", net.hog_mean)
                self.register_buffer("hog_proj", net.hog_proj)

            def forward(self, x, p):
                if self.cnn is not None:
                    f = self.cnn(x)
                else:
                    f = x if self.hog_proj is None else (x - self.hog_mean) @ self.hog_proj
                ls = self.s2l(f)
                lp = self.p2l(p)
                # one batch through the shared decoders: their BatchNorm statistics are then
                # those of latent codes from both encoders, in training as at inference
                # (two separate calls would mix two distributions into the running stats)
                z = torch.cat([ls, lp])
                pp, mm = self.l2p(z), self.l2m(z)
                n = ls.shape[0]
                out = (pp[:n], mm[:n], mm[n:], pp[n:], ls, lp)
                return out + ((self.baseline(x),) if self.baseline is not None else ())

        return Joint(net, baseline)


def _gradient_scales(joint, params: list, tr: _Arrays, per_rank: int, dev, cfg: TrainConfig, batches: int = 4) -> dict | None:
    """The paper's rule measured: the mean L2 norm, over a few training batches, of each
    unweighted term's gradient on the trainable weights ({term: norm}); None without any."""
    import torch
    import torch.nn.functional as F

    if not params:
        return None
    rng = np.random.default_rng([cfg.seed, 0x6AD])
    sums = np.zeros(len(TERMS))
    joint.train()
    for _ in range(batches):
        rows = rng.choice(len(tr.p), min(per_rank, len(tr.p)), replace=False)
        views = rng.integers(0, tr.x.shape[1], len(rows))
        x, p, m = (torch.as_tensor(a).to(dev) for a in (tr.x[rows, views], tr.p[rows], tr.m[rows]))
        out = joint(x, p)
        terms = [F.mse_loss(out[0], p), F.mse_loss(out[1], m), F.mse_loss(out[2], m), F.mse_loss(out[3], p)]
        for i, term in enumerate(terms):
            grads = torch.autograd.grad(term, params, retain_graph=i < len(terms) - 1, allow_unused=True)
            sums[i] += math.sqrt(sum(float((g ** 2).sum()) for g in grads if g is not None))
    return {t: float(v / batches) for t, v in zip(TERMS, sums)}


def _warm_start(model: GarmentModel, tr: _Arrays, cfg: TrainConfig, ctx: Context) -> None:
    """Start every mapping at its closed-form linear solution over the whole train part."""
    from .warmstart import apply_warm_start, warm_start

    net = model.net
    mean, proj = net.hog_mean.cpu().numpy().astype(np.float64), net.hog_proj.cpu().numpy().astype(np.float64)
    norms = np.linalg.norm(proj, axis=0)
    scale = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 0.0)
    # the clean view only: a ridge fitted on the augmented views too did worse on clean sketches
    # (skirt, train-v2: 25.3 against 23.7 mm); the blocks still train on every view
    parts = ctx.all_gather((tr.x[:, 0], tr.p, tr.m))
    feat = ((np.concatenate([q[0] for q in parts]) - mean) @ proj)[:, None]
    w = cfg.loss_weights
    ws = warm_start(feat, scale, np.concatenate([q[1] for q in parts]), np.concatenate([q[2] for q in parts]),
                    model.config.latent_dim, weights=(w[0] + w[3], w[1] + w[2]))
    apply_warm_start(net, ws)
    for name in ("s2l", "p2l", "l2p", "l2m"):
        getattr(net, name).linear.requires_grad_(False)  # Adam's steps would walk off the optimum
    ctx.log(f"train {model.garment_type}: closed-form start (the latent code keeps {100 * ws.explained:.1f} % "
            f"of the target variance)")


def _copy_state(module) -> dict:
    return {k: v.detach().cpu().clone() for k, v in module.state_dict().items()}


def _val_terms(joint, va: _Arrays | None, dev, ctx: Context) -> np.ndarray | None:
    """Mean validation terms over all ranks' validation shards (clean views)."""
    import torch

    sums = np.zeros(len(TERMS) + 2)
    if va is not None and len(va.p):
        joint.eval()
        with torch.no_grad():
            out = joint(torch.as_tensor(va.x[:, 0]).to(dev), torch.as_tensor(va.p).to(dev))
            p = torch.as_tensor(va.p).to(dev)
            m = torch.as_tensor(va.m).to(dev)
            n = len(va.p)
            sq = [((out[0] - p) ** 2).mean(1).sum(), ((out[1] - m) ** 2).mean(1).sum(), ((out[2] - m) ** 2).mean(1).sum(),
                  ((out[3] - p) ** 2).mean(1).sum()]
            sq.append(((out[6] - m) ** 2).mean(1).sum() if len(out) > 6 else torch.tensor(0.0))
            sums[:5] = [float(v) for v in sq]
            sums[5] = n
    tot = ctx.all_sum(sums)
    if tot[5] <= 0:
        return None
    return tot[:5] / tot[5]


def _progress(ctx: Context, garment_type: str, cfg: TrainConfig, rec: dict, history: list, epoch: int, stop: bool) -> None:
    every = max(1, cfg.epochs // 40)
    if not (epoch == 0 or (epoch + 1) % every == 0 or epoch + 1 == cfg.epochs or stop):
        return
    recent = [h["seconds"] for h in history[-20:]]
    per = float(np.mean(recent)) if recent else 0.0
    eta = per * (cfg.epochs - epoch - 1)
    val = f"  val {rec['val_loss']:.4f} (m_from_s {rec['val_m_from_s']:.4f})" if "val_loss" in rec else ""
    ctx.log(f"train {garment_type} [{cfg.model.feature}]: epoch {epoch + 1}/{cfg.epochs}  loss {rec['train_loss']:.4f}"
            f"{val}  lr {rec['lr']:.2e}  {per:.2f} s/epoch  ETA {int(eta) // 60}m{int(eta) % 60:02d}s"
            + ("  (early stop: no better validation loss for " + str(cfg.patience) + " epochs)" if stop else ""))


# ---------------------------------------------------------------- the Siamese style metric


def hog_distance_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, d), (m, d) -> (n, m) Euclidean distances (float64)."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None] - 2.0 * a @ b.T
    return np.sqrt(np.maximum(d2, 0.0))


def train_style(model: GarmentModel, m: np.ndarray, hog: np.ndarray, cfg: TrainConfig, val_m: np.ndarray | None = None,
                val_hog: np.ndarray | None = None, log: Callable[[str], None] = print) -> dict:
    """Train the Siamese 𝒢 (model.net.style) so that |𝒢(M) - 𝒢(M')| matches the HOG
    distance of the two drapes' clean sketches (divided by the median training pair
    distance, stored as ``meta["style_hog_scale"]``). Returns figures: the Pearson
    correlation of embedding and HOG distances on training and validation pairs."""
    import torch

    torch.manual_seed(cfg.seed + 1)
    net = model.net.style
    d = hog_distance_matrix(hog, hog)
    iu = np.triu_indices(len(d), 1)
    scale = float(np.median(d[iu])) if len(iu[0]) else 1.0
    scale = scale if scale > 0 else 1.0
    target = torch.as_tensor(d / scale, dtype=torch.float32)
    mt = torch.as_tensor(m, dtype=torch.float32)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3, weight_decay=cfg.weight_decay)
    rng = np.random.default_rng([cfg.seed, 0x57E])
    n = len(m)
    bs = min(64, n)
    steps = max(1, math.ceil(n / bs)) * 4
    t0 = time.perf_counter()
    for ep in range(cfg.style_epochs):
        net.train()
        for g in opt.param_groups:
            g["lr"] = 1e-3 * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * ep / max(1, cfg.style_epochs - 1))))
        for _ in range(steps):
            i = torch.as_tensor(rng.integers(0, n, bs))
            j = torch.as_tensor(rng.integers(0, n, bs))
            e = net(torch.cat([mt[i], mt[j]]))
            dist = torch.sqrt(((e[:bs] - e[bs:]) ** 2).sum(1) + 1e-8)
            loss = ((dist - target[i, j]) ** 2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
    net.eval()
    model.meta["style_hog_scale"] = scale
    out = {"style_train_corr": _style_corr(model, m, hog), "style_seconds": time.perf_counter() - t0,
           "style_hog_scale": scale}
    if val_m is not None and len(val_m) >= 3:
        out["style_val_corr"] = _style_corr(model, val_m, val_hog)
    log(f"train {model.garment_type}: style metric, {cfg.style_epochs} epochs, correlation with HOG distances "
        f"{out['style_train_corr']:.3f} (train)" + (f", {out['style_val_corr']:.3f} (validation)" if "style_val_corr" in out else ""))
    return out


def _fit_style_maps(model: GarmentModel, p: np.ndarray, hog: np.ndarray, vparts: list, ctx: Context) -> dict:
    """The closed-form style maps (:mod:`.stylemap`) on the train part; figures on the validation part."""
    from .stylemap import fit_model_style_maps

    vp = np.concatenate([v[2] for v in vparts]) if vparts else None
    vh = np.concatenate([v[1] for v in vparts]) if vparts else None
    maps = fit_model_style_maps(model, p, hog, vp, vh)
    out = {}
    for sp, sm in maps.items():
        out.update({f"style_map_{sp}_{k}": v for k, v in sm.figures.items()})
    ctx.log(f"train {model.garment_type}: closed-form style maps, correlation with HOG distances "
            + ", ".join(f"{sp} {sm.figures['train_corr']:.3f} (train) {sm.figures.get('val_corr', float('nan')):.3f} (validation)"
                        for sp, sm in maps.items()))
    return out


def style_distances(model: GarmentModel, m: np.ndarray) -> np.ndarray:
    """(n, n) distances of the style embeddings of scaled PCA coefficients ``m``."""
    import torch

    with torch.no_grad():
        e = model.net.style(torch.as_tensor(np.asarray(m, np.float32))).numpy()
    return hog_distance_matrix(e, e)


def _style_corr(model: GarmentModel, m: np.ndarray, hog: np.ndarray) -> float:
    iu = np.triu_indices(len(m), 1)
    a = style_distances(model, m)[iu]
    b = hog_distance_matrix(hog, hog)[iu]
    if len(a) < 2 or a.std() == 0 or b.std() == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


# ---------------------------------------------------------------- one process, end to end


def train_local(index: TypeIndex, cfg: TrainConfig, ctx: Context | None = None) -> tuple[FitResult, Prep]:
    """Prepare, read and fit one type in this process (tests, learning curves)."""
    prep = prepare_type(index, cfg)
    model = new_model(prep, cfg)
    tr = read_samples(index.url, index.garment_type, index.train, storage_options=cfg.storage_options)
    va = read_samples(index.url, index.garment_type, index.val, storage_options=cfg.storage_options)
    return fit(model, tr, va, cfg, ctx), prep
