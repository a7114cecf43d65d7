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
    """Wall-clock budget of one sample's drape (all solver attempts together)."""
    retry_gentler: bool = True
    """Retry a failed drape once with a gentler setting (inside the budget)."""
    drape: dict = field(default_factory=dict)
    """Overrides of :class:`garment_ops.drape.DrapeSettings` fields (e.g. max_frames)."""
    max_task_retries: int = 3
    """Ray retries of a sample whose worker process or node died."""
    hard_timeout_s: float | None = None
    """A sample's task running longer than this is cancelled and recorded as failed
    (``hard_timeout``); None: 3 x time_budget_s + 120 s. A safety net for hangs: the
    drape itself stops at its budget."""
    workers: int | None = None
    """CPUs of an embedded Ray (None: all of this machine); ignored on a cluster."""
    progress_interval_s: float = 30.0
    """Seconds between progress lines when not in a terminal (job logs)."""

    # ------------------------------------------------------------------ checks
    def __post_init__(self) -> None:
        types = tuple(self.garment_types)
        object.__setattr__(self, "garment_types", types)
        if not types or len(set(types)) != len(types) or any(t not in TYPES for t in types):
            raise GarmentError(f"garment_types must be distinct names out of {', '.join(TYPES)}, got {list(types)}")
        _int(self.samples_per_type, "samples_per_type", 1)
        if self.body.mode not in ("shape_space", "mean"):
            raise GarmentError(f"body.mode must be 'shape_space' or 'mean', got {self.body.mode!r}")
        if not (0.0 < float(self.body.scale) <= 1.0):
            raise GarmentError(f"body.scale must be in (0, 1], got {self.body.scale}")
        if self.resolution not in ("coarse", "default"):
            raise GarmentError(f"resolution must be 'coarse' or 'default', got {self.resolution!r}")
        _int(self.sketches_per_drape, "sketches_per_drape", 1, 16)
        _int(self.sketch_size, "sketch_size", 16, 1024)
        if not (0.0 <= float(self.test_fraction) < 1.0):
            raise GarmentError(f"test_fraction must be in [0, 1), got {self.test_fraction}")
        _int(self.seed, "seed", 0)
        if not isinstance(self.store, str) or not self.store:
            raise GarmentError("store must be a path or URL")
        if not (isinstance(self.time_budget_s, (int, float)) and math.isfinite(self.time_budget_s) and self.time_budget_s > 0):
            raise GarmentError(f"time_budget_s must be a positive number of seconds, got {self.time_budget_s}")
        _int(self.max_task_retries, "max_task_retries", 0, 100)
        if self.hard_timeout_s is not None and not (isinstance(self.hard_timeout_s, (int, float))
                                                    and math.isfinite(self.hard_timeout_s) and self.hard_timeout_s > 0):
            raise GarmentError(f"hard_timeout_s must be a positive number of seconds or null, got {self.hard_timeout_s}")
        if self.workers is not None:
            _int(self.workers, "workers", 1)
        if not self.progress_interval_s > 0:
            raise GarmentError("progress_interval_s must be positive")
        from garment_ops.drape.draper import DrapeSettings  # noqa: PLC0415 (pure, no kernels)

        known = {f.name for f in dataclasses.fields(DrapeSettings)} - {"budget_s"}
        bad = [k for k in self.drape if k not in known]
        if bad:
            raise GarmentError(f"unknown drape setting(s) {bad}; known: {', '.join(sorted(known))} (the budget is time_budget_s)")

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
        raise GarmentError(f"{name} must be an integer {rng}, got {v!r}")


def from_dict(data: Mapping[str, Any]) -> BuildConfig:
    """A :class:`BuildConfig` from a mapping; unknown keys are an error."""
    if not isinstance(data, Mapping):
        raise GarmentError("a build config must be a mapping of field: value")
    known = {f.name for f in dataclasses.fields(BuildConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise GarmentError(f"unknown config field(s) {unknown}; known: {', '.join(sorted(known))}")
    kw = dict(data)
    if "body" in kw:
        b = kw["body"]
        if isinstance(b, str):
            b = {"mode": b}
        if not isinstance(b, Mapping):
            raise GarmentError("body must be a mapping {mode, scale}")
        bad = sorted(set(b) - {"mode", "scale"})
        if bad:
            raise GarmentError(f"unknown body field(s) {bad}; known: mode, scale")
        kw["body"] = BodySampling(**b)
    if "garment_types" in kw and isinstance(kw["garment_types"], str):
        kw["garment_types"] = [t.strip() for t in kw["garment_types"].split(",")]
    if "garment_types" in kw:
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


def load_config(path: str | Path, **overrides) -> BuildConfig:
    """Read a YAML (.yaml/.yml) or JSON config file; ``overrides`` that are not None replace fields."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise GarmentError(f"no such config file: {p}") from None
    except OSError as exc:
        raise GarmentError(f"cannot read {p}: {exc.strerror or exc}") from None
    if p.suffix.lower() in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:  # pragma: no cover - PyYAML comes with the workflow extra
            raise GarmentError("YAML configs need PyYAML (pip install 'garment-ops[workflow]')") from None
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise GarmentError(f"{p} is not valid YAML: {exc}") from None
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise GarmentError(f"{p} is not valid JSON ({exc.msg} at line {exc.lineno})") from None
    data = dict(data or {})
    data.update({k: v for k, v in overrides.items() if v is not None})
    return from_dict(data)
