"""The one typed config of a dataset build.

A YAML or JSON file maps onto :class:`BuildConfig`; unknown keys are an error
(a typo never passes silently), every value is checked. ``identity()`` is the
part of the config that decides what sample ``i`` of type ``T`` is: a resumed or
grown build must agree with the store on it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from garment_ops.errors import GarmentError
from garment_ops.limits import MAX_SAMPLES_PER_TYPE, MAX_SEED, MAX_TIME_BUDGET_S, MAX_WORKERS, check_number, clip, echo_names

TYPES = ("shirt", "skirt", "kimono")


@dataclass(frozen=True)
class BodySampling:
    """How each sample's body is drawn from the 10-d shape space."""

    mode: str = "shape_space"
    """"shape_space": B ~ N(0, scale^2 I) truncated to the valid box, one draw per
    sample; "mean": every sample on the mean body."""
    scale: float = 1.0
    """Standard deviation of each beta (<= 1 keeps the draws inside the box)."""


@dataclass(frozen=True)
class BuildConfig:
    """A dataset build: what to sample, how to drape and sketch it, where to write."""

    name: str = "dataset"
    """A label for logs and the MLflow run."""
    garment_types: tuple[str, ...] = TYPES
    """Garment types to build, each its own group in the store."""
    samples_per_type: int = 8000
    """Samples per garment type (growing it on an existing store appends)."""
    body: BodySampling = field(default_factory=BodySampling)
    resolution: str = "default"
    """Template mesh resolution: "coarse" (600-900 vertices) or "default" (2.5-3.7k)."""
    sketches_per_drape: int = 3
    """Sketches per drape: the clean rendering, then augmented ones."""
    sketch_size: int = 224
    """Sketch side, pixels."""
    test_fraction: float = 0.05
    """Share of samples in the test split (assigned by a hash of the index)."""
    seed: int = 0
    """Build seed: sample i of type T is derived from (seed, T, i) alone."""
    store: str = "out/dataset.zarr"
    """Zarr v3 store: a local path or an fsspec URL (s3://bucket/key.zarr, ...)."""
    storage_options: dict = field(default_factory=dict)
    """fsspec options of a remote store (credentials come from the environment)."""
    mlflow_uri: str | None = None
    """MLflow tracking URI (absolute); None: sqlite next to a local store, off for a remote one."""
    mlflow_experiment: str = "garment-dataset"
    time_budget_s: float = 120.0
    """CPU-time budget of one sample's drape (all solver attempts together), seconds of
    the simulating process: the same on a busy or a quiet machine."""
    retry_gentler: bool = True
    """Retry a failed drape once with a gentler setting (inside the budget)."""
    drape: dict = field(default_factory=dict)
    """Overrides of :class:`garment_ops.drape.DrapeSettings` fields (e.g. max_frames)."""
    max_task_retries: int = 3
    """Ray retries of a sample whose worker process or node died."""
    hard_timeout_s: float | None = None
    """A sample's task running longer than this is cancelled and recorded as failed
    (``hard_timeout``); None: 4 x time_budget_s + 180 s of wall clock. A safety net for
    hangs: the drape itself stops at its CPU budget."""
    workers: int | None = None
    """CPUs of an embedded Ray (None: all of this machine); ignored on a cluster."""
    device: str = "cpu"
    """Where the drapes run: "cpu", "cuda" (Warp's CUDA device; each Ray task asks for
    ``gpus_per_task`` of a GPU) or "auto" (cuda when the Ray cluster has GPUs, else cpu).
    Not part of :meth:`identity`: a store may be resumed on another device."""
    gpus_per_task: float = 0.25
    """Share of one GPU a drape task asks Ray for on cuda (0.25: four drapes per GPU)."""
    progress_interval_s: float = 30.0
    """Seconds between progress lines when not in a terminal (job logs)."""

    # ------------------------------------------------------------------ checks
    def __post_init__(self) -> None:
        """Every field type- and range-checked (GarmentError naming the field)."""
        if isinstance(self.garment_types, (str, bytes)) or not isinstance(self.garment_types, (list, tuple)):
            raise GarmentError(f"garment_types must be a list out of {', '.join(TYPES)}, got {clip(self.garment_types)}")
        types = tuple(self.garment_types)
        object.__setattr__(self, "garment_types", types)
        if not types or len(set(map(repr, types))) != len(types) or any(t not in TYPES for t in types):
            raise GarmentError(f"garment_types must be distinct names out of {', '.join(TYPES)}, got {clip(list(types))}")
        _str(self.name, "name")
        _int(self.samples_per_type, "samples_per_type", 1, MAX_SAMPLES_PER_TYPE)
        if not isinstance(self.body, BodySampling):
            raise GarmentError("body must be a mapping {mode, scale}")
        if self.body.mode not in ("shape_space", "mean"):
            raise GarmentError(f"body.mode must be 'shape_space' or 'mean', got {clip(self.body.mode)}")
        _num(self.body.scale, "body.scale", 0.0, 1.0, low_open=True)
        if self.resolution not in ("coarse", "default"):
            raise GarmentError(f"resolution must be 'coarse' or 'default', got {clip(self.resolution)}")
        _int(self.sketches_per_drape, "sketches_per_drape", 1, 16)
        _int(self.sketch_size, "sketch_size", 16, 1024)
        _num(self.test_fraction, "test_fraction", 0.0, 1.0)
        if self.test_fraction >= 1.0:
            raise GarmentError(f"test_fraction must be in [0, 1), got {self.test_fraction}")
        _int(self.seed, "seed", 0, MAX_SEED)
        _str(self.store, "store (a path or URL)")
        if not isinstance(self.storage_options, dict):
            raise GarmentError("storage_options must be a mapping")
        if self.mlflow_uri is not None:
            _str(self.mlflow_uri, "mlflow_uri", empty=True)
        _str(self.mlflow_experiment, "mlflow_experiment")
        _num(self.time_budget_s, "time_budget_s (CPU seconds)", 0.0, MAX_TIME_BUDGET_S, low_open=True)
        if not isinstance(self.retry_gentler, bool):
            raise GarmentError(f"retry_gentler must be true or false, got {clip(self.retry_gentler)}")
        _int(self.max_task_retries, "max_task_retries", 0, 100)
        if self.hard_timeout_s is not None:
            _num(self.hard_timeout_s, "hard_timeout_s (seconds, or null)", 0.0, MAX_TIME_BUDGET_S, low_open=True)
        if self.workers is not None:
            _int(self.workers, "workers", 1, MAX_WORKERS)
        _num(self.progress_interval_s, "progress_interval_s", 0.0, MAX_TIME_BUDGET_S, low_open=True)
        from garment_ops.drape.device import check_device_name  # noqa: PLC0415 (pure, no Warp)

        check_device_name(self.device)
        _num(self.gpus_per_task, "gpus_per_task", 0.0, 1.0, low_open=True)
        if not isinstance(self.drape, dict):
            raise GarmentError("drape must be a mapping of DrapeSettings overrides")
        if "budget_s" in self.drape:
            raise GarmentError("drape.budget_s cannot be set: the budget is time_budget_s")
        if "device" in self.drape:
            raise GarmentError("drape.device cannot be set: the device is the build's device (cpu, cuda or auto)")
        from garment_ops.drape.settings import settings_with  # noqa: PLC0415 (pure, no kernels)

        settings_with(self.drape)  # names, types and ranges, like every other field

    # ------------------------------------------------------------------ views
    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["garment_types"] = list(self.garment_types)
        return d

    def identity(self) -> dict:
        """What decides the content of sample i: must match the store to resume or grow."""
        d = self.to_dict()
        keep = ("garment_types", "body", "resolution", "sketches_per_drape", "sketch_size", "test_fraction", "seed",
                "drape", "retry_gentler")
        return {k: d[k] for k in keep}

    def replace(self, **changes) -> "BuildConfig":
        return dataclasses.replace(self, **changes)


def _int(v: Any, name: str, low: int, high: int | None = None) -> None:
    if isinstance(v, bool) or not isinstance(v, int) or v < low or (high is not None and v > high):
        rng = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise GarmentError(f"{name} must be an integer {rng}, got {clip(v)}")


def _num(v: Any, name: str, low: float, high: float, low_open: bool = False) -> None:
    check_number(v, name, low, high, low_open=low_open)


def _str(v: Any, name: str, empty: bool = False) -> None:
    if not isinstance(v, str) or (not v and not empty):
        raise GarmentError(f"{name} must be a non-empty string, got {clip(v)}")


def from_dict(data: Mapping[str, Any]) -> BuildConfig:
    """A :class:`BuildConfig` from a mapping; unknown keys are an error."""
    if not isinstance(data, Mapping):
        raise GarmentError(f"a build config must be a mapping of field: value, got a {type(data).__name__}")
    known = {f.name for f in dataclasses.fields(BuildConfig)}
    unknown = sorted(str(k) for k in data if k not in known)
    if unknown:
        raise GarmentError(f"unknown config field(s) {echo_names(unknown)}; known: {', '.join(sorted(known))}")
    kw = dict(data)
    if "body" in kw:
        b = kw["body"]
        if isinstance(b, str):
            b = {"mode": b}
        if not isinstance(b, Mapping):
            raise GarmentError("body must be a mapping {mode, scale}")
        bad = sorted(map(str, set(b) - {"mode", "scale"}))
        if bad:
            raise GarmentError(f"unknown body field(s) {echo_names(bad)}; known: mode, scale")
        kw["body"] = BodySampling(**b)
    if "garment_types" in kw and isinstance(kw["garment_types"], str):
        kw["garment_types"] = [t.strip() for t in kw["garment_types"].split(",")]
    if isinstance(kw.get("garment_types"), list):
        kw["garment_types"] = tuple(kw["garment_types"])
    for k in ("drape", "storage_options"):
        if kw.get(k) is None:
            kw[k] = {}
        elif not isinstance(kw[k], Mapping):
            raise GarmentError(f"{k} must be a mapping")
        else:
            kw[k] = dict(kw[k])
    try:
        return BuildConfig(**kw)
    except TypeError as exc:
        raise GarmentError(f"bad build config: {exc}") from None


REQUIRED_FIELDS = ("samples_per_type", "store")
"""Fields a config file must give (``store`` may come from ``--store`` instead):
an empty file never starts a default 24,000-sample build."""


def load_config(path: str | Path, **overrides) -> BuildConfig:
    """Read a YAML (.yaml/.yml) or JSON config file; ``overrides`` that are not None replace fields.

    The file must be a mapping holding :data:`REQUIRED_FIELDS`; its size,
    encoding and nesting are bounded (:mod:`garment_ops.inputs`)."""
    from garment_ops.inputs import parse_json, parse_yaml, read_text

    p = Path(path)
    text = read_text(p, "config")
    if p.suffix.lower() in (".yaml", ".yml"):
        data = parse_yaml(text, "config", str(p))
    else:
        data = parse_json(text, "config", str(p))
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise GarmentError(f"config: {p} must be a mapping of field: value, got a {type(data).__name__}"
                           f" (required: {', '.join(REQUIRED_FIELDS)})")
    data = {str(k): v for k, v in data.items()}
    data.update({k: v for k, v in overrides.items() if v is not None})
    missing = [k for k in REQUIRED_FIELDS if k not in data]
    if missing:
        raise GarmentError(f"config: {p} lacks required field(s) {', '.join(missing)}"
                           f" (required: {', '.join(REQUIRED_FIELDS)}; see configs/tiny.yaml)")
    return from_dict(data)
