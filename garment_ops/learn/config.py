"""The one typed config of a training run (``configs/train/*.yaml``).

A YAML or JSON file maps onto :class:`TrainConfig`; unknown keys are an error at every
level (a typo never passes silently) and every value is checked. ``model`` holds the
network sizes (:class:`~garment_ops.learn.model.ModelConfig`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from garment_ops.errors import GarmentError

from .model import ModelConfig

TYPES = ("shirt", "skirt", "kimono")
SCHEDULES = ("cosine", "constant", "step")


@dataclass(frozen=True)
class TrainConfig:
    """Joint training of the shared shape space, one model per garment type."""

    name: str = "shape-space"
    """A label for logs, the MLflow run and Ray Train's run folder."""
    store: str = "out/datasets/small.zarr"
    """The dataset store (a path or fsspec URL) written by ``garment dataset build``."""
    storage_options: dict = field(default_factory=dict)
    """fsspec options of a remote store (credentials come from the environment)."""
    garment_types: tuple[str, ...] = TYPES
    """Types to train (each its own model, registered as ``garment-<type>``)."""
    model: ModelConfig = field(default_factory=ModelConfig)
    epochs: int = 300
    """Maximum epochs of the joint training (early stopping may end it sooner)."""
    batch_size: int = 64
    """Samples per step over all workers."""
    lr: float = 1e-3
    """Peak learning rate (Adam)."""
    lr_schedule: str = "cosine"
    """"cosine" (to lr x min_lr_fraction at the last epoch), "step" (x 0.3 at 50 % and 80 %) or "constant"."""
    min_lr_fraction: float = 0.02
    weight_decay: float = 1e-5
    loss_weights: tuple[float, float, float, float] = (40.0, 40.0, 1.0, 1.0)
    """w1..w4 of the joint loss: P from S, M from S, M from P, P from P (the paper: w1 = w2 = 40 w3 = 40 w4)."""
    latent_weight: float = 0.0
    """Weight of an extra term beyond the paper, |f_S2L(S) - f_P2L(P)|^2 with the parameter
    code held fixed: it pulls a sketch's code to its design's (0: the paper's loss)."""
    patience: int = 60
    """Stop after this many epochs without a better validation loss (0: never stop early)."""
    early_stop_on: str = "m_from_s"
    """The validation figure early stopping and the kept epoch follow: "m_from_s" (sketch -> mesh,
    what a designer sees; the direct baseline is judged by the same term) or "loss" (the weighted joint loss)."""
    val_fraction: float = 0.1
    """Share of the train split held out for early stopping (none below 10 samples)."""
    seed: int = 0
    """Seeds initialisation, the validation part, batches and sketch views."""
    max_train_samples: int | None = None
    """Keep only this many training samples per type (learning curves); None: all."""
    style_epochs: int = 150
    """Epochs of the Siamese style metric, trained after the joint model."""
    baseline: bool = True
    """Also train the direct S -> M baseline (same networks, only the M-from-S term) for evaluation."""
    workers: int = 1
    """Ray Train workers (DDP); each reads its own shard of the store."""
    use_gpu: bool = False
    """One GPU per worker (a cluster with a GPU worker group)."""
    threads_per_worker: int = 1
    """torch threads per worker."""
    mlflow_uri: str | None = None
    """Tracking URI (absolute); None: sqlite next to a local store; "off" disables."""
    mlflow_experiment: str = "garment-shape-space"
    register: bool = True
    """Register each type's model as ``garment-<type>`` with the alias ``candidate``."""
    storage_path: str | None = None
    """Where Ray Train keeps checkpoints (a path or URL); None: ``train_runs/`` next to a local store."""
    checkpoint_every: int = 1
    """Epochs between Ray Train checkpoints (a stopped run resumes from the last one)."""
    eval_simulate: int = 0
    """After training, drape this many test predictions with Newton and report the distance (0: skip)."""

    def __post_init__(self) -> None:
        types = tuple(self.garment_types)
        object.__setattr__(self, "garment_types", types)
        if not types or len(set(types)) != len(types) or any(t not in TYPES for t in types):
            raise GarmentError(f"garment_types must be distinct names out of {', '.join(TYPES)}, got {list(types)}")
        if not isinstance(self.store, str) or not self.store:
            raise GarmentError("store must be a path or URL of a dataset store")
        if not isinstance(self.model, ModelConfig):
            raise GarmentError("model must be a mapping of model settings")
        _int(self.epochs, "epochs", 1, 100_000)
        _int(self.batch_size, "batch_size", 2, 65_536)
        _num(self.lr, "lr", 0.0, 10.0)
        if self.lr_schedule not in SCHEDULES:
            raise GarmentError(f"lr_schedule must be one of {', '.join(SCHEDULES)}, got {self.lr_schedule!r}")
        _num(self.min_lr_fraction, "min_lr_fraction", 0.0, 1.0, low_open=False)
        _num(self.weight_decay, "weight_decay", 0.0, 1.0, low_open=False)
        w = tuple(self.loss_weights)
        object.__setattr__(self, "loss_weights", w)
        if len(w) != 4 or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or x < 0 for x in w) \
                or sum(w) <= 0:
            raise GarmentError(f"loss_weights must be 4 non-negative numbers (w1..w4), not all 0, got {list(w)}")
        _num(self.latent_weight, "latent_weight", 0.0, 1e6, low_open=False)
        _int(self.patience, "patience", 0, 100_000)
        if self.early_stop_on not in ("m_from_s", "loss"):
            raise GarmentError(f"early_stop_on must be 'm_from_s' or 'loss', got {self.early_stop_on!r}")
        _num(self.val_fraction, "val_fraction", 0.0, 0.5, low_open=False)
        _int(self.seed, "seed", 0, 2**63 - 1)
        if self.max_train_samples is not None:
            _int(self.max_train_samples, "max_train_samples", 2, 10**9)
        _int(self.style_epochs, "style_epochs", 0, 100_000)
        for name in ("baseline", "use_gpu", "register"):
            if not isinstance(getattr(self, name), bool):
                raise GarmentError(f"{name} must be true or false, got {getattr(self, name)!r}")
        _int(self.workers, "workers", 1, 1024)
        _int(self.threads_per_worker, "threads_per_worker", 1, 256)
        _int(self.eval_simulate, "eval_simulate", 0, 1000)
        _int(self.checkpoint_every, "checkpoint_every", 1, 100_000)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["garment_types"] = list(self.garment_types)
        d["loss_weights"] = list(self.loss_weights)
        d["model"] = self.model.to_dict()
        return d

    def replace(self, **changes) -> "TrainConfig":
        return dataclasses.replace(self, **changes)


def _int(v: Any, name: str, low: int, high: int) -> None:
    if isinstance(v, bool) or not isinstance(v, int) or not (low <= v <= high):
        raise GarmentError(f"{name} must be an integer in [{low}, {high}], got {v!r}")


def _num(v: Any, name: str, low: float, high: float, low_open: bool = True) -> None:
    ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) and v <= high
    ok = ok and (v > low if low_open else v >= low)
    if not ok:
        raise GarmentError(f"{name} must be a number in {'(' if low_open else '['}{low:g}, {high:g}], got {v!r}")


def from_dict(data: Any) -> TrainConfig:
    """A :class:`TrainConfig` from a mapping; unknown keys are an error."""
    if not isinstance(data, Mapping):
        raise GarmentError(f"a train config must be a mapping of field: value, got {type(data).__name__}")
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(map(str, set(data) - known))
    if unknown:
        raise GarmentError(f"unknown train config field(s) {unknown[:10]}; known: {', '.join(sorted(known))}")
    kw = dict(data)
    m = kw.get("model")
    if m is not None:
        if not isinstance(m, Mapping):
            raise GarmentError("model must be a mapping of model settings")
        mknown = {f.name for f in dataclasses.fields(ModelConfig)}
        bad = sorted(map(str, set(m) - mknown))
        if bad:
            raise GarmentError(f"unknown model setting(s) {bad[:10]}; known: {', '.join(sorted(mknown))}")
        try:
            kw["model"] = ModelConfig(**m)
        except TypeError as exc:
            raise GarmentError(f"bad model settings: {exc}") from None
    else:
        kw.pop("model", None)
    if isinstance(kw.get("garment_types"), str):
        kw["garment_types"] = [t.strip() for t in kw["garment_types"].split(",")]
    for k in ("garment_types", "loss_weights"):
        if k in kw:
            if not isinstance(kw[k], (list, tuple)):
                raise GarmentError(f"{k} must be a list")
            kw[k] = tuple(kw[k])
    if kw.get("storage_options") is None:
        kw["storage_options"] = {}
    elif not isinstance(kw["storage_options"], Mapping):
        raise GarmentError("storage_options must be a mapping")
    try:
        return TrainConfig(**kw)
    except TypeError as exc:
        raise GarmentError(f"bad train config: {exc}") from None


def load_config(path: str | Path, **overrides) -> TrainConfig:
    """Read a YAML or JSON train config (size, encoding and nesting bounded by
    :mod:`garment_ops.inputs`); ``overrides`` that are not None replace fields."""
    from garment_ops.inputs import parse_json, parse_yaml, read_text

    p = Path(path)
    text = read_text(p, "train config")
    data = (parse_yaml if p.suffix.lower() in (".yaml", ".yml") else parse_json)(text, "train config", str(p))
    if data is None:
        raise GarmentError(f"train config: {p} is empty; it needs at least 'store' (see configs/train/default.yaml)")
    if not isinstance(data, Mapping):
        raise GarmentError(f"train config: {p} must hold a mapping of field: value, got a {type(data).__name__}")
    data = {str(k): v for k, v in data.items()}
    data.update({k: v for k, v in overrides.items() if v is not None})
    return from_dict(data)
