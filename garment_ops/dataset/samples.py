"""One sample of a dataset store: what its task writes, and reading it back whole.

The arrays and their shapes are the store's schema (see :mod:`garment_ops.dataset.store`);
each task writes only its own index, one chunk per array, the status last.
Pure: zarr and numpy only.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from garment_ops.errors import GarmentError

from .store import OK, STATUS_NAMES, check_root, code_name, open_root

# ---------------------------------------------------------------- per-sample writes


@dataclasses.dataclass
class SampleRecord:
    """What one task writes for its index."""

    status: int
    reason: str
    seed: int
    params: np.ndarray | None = None
    material: np.ndarray | None = None
    betas: np.ndarray | None = None
    verts: np.ndarray | None = None
    uv: np.ndarray | None = None
    sketches: np.ndarray | None = None
    """(A, S, S) float32 white = 1 (converted to uint8)."""
    stats: dict = dataclasses.field(default_factory=dict)


def sketch_to_uint8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(np.asarray(img, np.float32) * 255.0), 0, 255).astype(np.uint8)


def bump_sim_count(grp, index: int) -> int:
    """Count one more simulation of ``index`` (only its own task writes it)."""
    arr = grp["sim_count"]
    c = int(arr[index]) + 1
    arr[index] = c
    return c


def mark_started(grp, index: int) -> None:
    """Record when a task started ``index`` (the driver's watchdog reads it)."""
    grp["started_at"][int(index)] = time.time()


def write_sample(grp, index: int, rec: SampleRecord) -> float:
    """Write every array of one sample, the status last. Returns the seconds taken."""
    t0 = time.perf_counter()
    i = int(index)
    code = reason_code(grp, rec.reason)
    grp["seed"][i] = np.uint64(rec.seed)
    for name in ("params", "material", "betas"):
        val = getattr(rec, name)
        if val is not None:
            grp[name][i] = np.asarray(val, np.float64)
    if rec.verts is not None:
        grp["verts"][i] = np.asarray(rec.verts, np.float32)
    if rec.uv is not None:
        grp["uv"][i] = np.asarray(rec.uv, np.float32)
    if rec.sketches is not None:
        grp["sketches"][i] = sketch_to_uint8(rec.sketches)
    rec.stats["write_seconds"] = time.perf_counter() - t0
    names = list(grp.attrs["stats_names"])
    row = np.full(len(names), np.nan, np.float32)
    for k, name in enumerate(names):
        v = rec.stats.get(name)
        if v is not None:
            row[k] = float(v)
    grp["stats"][i] = row
    grp["reason"][i] = code
    grp["finished_at"][i] = time.time()
    grp["status"][i] = rec.status  # last: a sample is ok only once all of it is written
    return time.perf_counter() - t0


def reason_code(grp, reason: str | None) -> int:
    codes = list(grp.attrs["reason_codes"])
    r = reason or ""
    if r not in codes:
        r = "task_error"
    return codes.index(r)


def quality_stats(quality) -> dict:
    """{"quality.<field>": float} of a drape's Quality (bools as 0/1)."""
    out = {}
    for f in dataclasses.fields(quality):
        v = getattr(quality, f.name)
        if isinstance(v, (bool, int, float, np.floating, np.integer)):
            out[f"quality.{f.name}"] = float(v)
    return out



# ---------------------------------------------------------------- reading one sample


SAMPLE_ARRAYS = ("status", "reason", "split", "seed", "sim_count", "finished_at", "params", "material", "betas",
                 "verts", "uv", "sketches", "stats")
OK_MUST_BE_FINITE = ("params", "material", "betas", "verts", "uv", "finished_at")
"""Arrays that an ok sample always has written: NaN there means a lost (deleted) chunk."""


def damage_hint(url: str) -> str:
    return f"garment dataset verify {url} --repair marks it for rebuilding"


def read_sample(url: str, garment_type: str, index: int, storage_options: dict | None = None) -> dict:
    """Every array and attribute of one sample, plus its type's template.

    A sample that cannot be read whole is a GarmentError naming the damaged
    array: a chunk that does not decode, or (for an ok sample) a chunk that is
    gone (its fill value, NaN or blank, where an ok sample always has data)."""
    root = open_root(url, "r", storage_options)
    check_root(root, url)
    if garment_type not in root:
        raise GarmentError(f"the store has no {garment_type!r} group; it has {', '.join(k for k in root.group_keys())}")
    grp = root[garment_type]
    n = int(grp["status"].shape[0])
    if not (0 <= int(index) < n):
        raise GarmentError(f"index {index} out of range: {garment_type} has samples 0..{n - 1}")
    i = int(index)
    a = dict(grp.attrs)
    raw = {}
    for name in SAMPLE_ARRAYS:
        try:
            raw[name] = np.asarray(grp[name][i])
        except Exception as exc:  # noqa: BLE001 - any codec or store error of a damaged chunk
            raise GarmentError(f"{garment_type} sample {i} is damaged: its {name!r} array cannot be read "
                               f"({type(exc).__name__}); {damage_hint(url)}") from None
    status_code = int(raw["status"])
    if status_code >= len(STATUS_NAMES):
        raise GarmentError(f"{garment_type} sample {i} is damaged: its status is {status_code}; {damage_hint(url)}")
    if status_code == OK:
        for name in OK_MUST_BE_FINITE:
            if not np.all(np.isfinite(raw[name])):
                raise GarmentError(f"{garment_type} sample {i} is damaged: it is ok but its {name!r} data are missing "
                                   f"(a lost chunk); {damage_hint(url)}")
        if np.all(raw["sketches"][0] == 255):
            raise GarmentError(f"{garment_type} sample {i} is damaged: it is ok but its 'sketches' data are missing "
                               f"(a lost chunk); {damage_hint(url)}")
    reason = code_name(a["reason_codes"], raw["reason"])
    stats = {k: (None if not math.isfinite(float(v)) else float(v)) for k, v in zip(a["stats_names"], raw["stats"])}
    return {
        "garment_type": garment_type,
        "index": i,
        "status": STATUS_NAMES[status_code],
        "reason": reason,
        "split": ("train", "test")[int(raw["split"]) if int(raw["split"]) in (0, 1) else 0],
        "seed": int(raw["seed"]),
        "sim_count": int(raw["sim_count"]),
        "finished_at": float(raw["finished_at"]),
        "params": dict(zip(a["param_names"], raw["params"].tolist())),
        "material": dict(zip(a["material_names"], raw["material"].tolist())),
        "betas": raw["betas"],
        "verts": raw["verts"],
        "uv": raw["uv"],
        "faces": np.asarray(a["template_faces"], np.int64),
        "sketches": raw["sketches"],
        "stats": stats,
        "reason_text": a["reason_texts"].get(reason, ""),
    }
