"""The dataset store: one Zarr v3 group per dataset, one subgroup per garment type.

Per sample along axis 0 (N samples allocated), every array written by the
simulation tasks has **one chunk per sample** (concurrent writers into a shared
chunk lose writes)::

    <type>/status      (N,)          uint8    0 pending, 1 ok, 2 failed (written last)
    <type>/reason      (N,)          uint8    index into attrs["reason_codes"] ("" for ok)
    <type>/seed        (N,)          uint64   the sample's seed (see garment_ops.dataset.specs)
    <type>/params      (N, d)        float64  garment parameters, attrs["param_names"] order
    <type>/material    (N, 3)        float64  stretch N/m, bend N*m, shear N/m
    <type>/betas       (N, 10)       float64  body shape
    <type>/verts       (N, V, 3)     float32  draped vertices, metres, template topology (NaN: none)
    <type>/uv          (N, V, 2)     float32  the sample's UVs (metres, fixed per-panel layout)
    <type>/sketches    (N, A, S, S)  uint8    A sketches per drape (0 = clean, then augmented), 255 = white
    <type>/stats       (N, K)        float32  attrs["stats_names"]: timings, frames, quality figures
    <type>/sim_count   (N,)          int32    how many times this sample was simulated
    <type>/started_at  (N,)          float64  unix time its (latest) task started it
    <type>/finished_at (N,)          float64  unix time its status was written
    <type>/split       (N,)          uint8    0 train, 1 test (written by the driver only)

Group attributes carry the template faces and reference UVs, parameter names,
ranges and units, the reason codes, the resolved config and the code version.
Pure: zarr and numpy only (no Ray, no MLflow).
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import math
import os
import time
from typing import Any

import numpy as np

from garment_ops.errors import GarmentError
from garment_ops.limits import VERIFY_BLOCK, clip, one_line

SCHEMA = "garment-ops/dataset"
SCHEMA_VERSION = 1
PENDING, OK, FAILED = 0, 1, 2
STATUS_NAMES = ("pending", "ok", "failed")
SPLIT_CHUNK = 4096

WORKFLOW_REASONS = {
    "pattern_error": "the sample's pattern could not be built",
    "sketch_error": "the drape could not be rendered as a sketch",
    "task_error": "the sample's task raised an unexpected error",
    "worker_lost": "the worker running the sample died more often than the retry limit",
    "hard_timeout": "the sample's task ran far past its time budget and was stopped",
}

TIMING_STATS = ("spec_seconds", "drape_seconds", "compile_seconds", "sketch_seconds", "write_seconds",
                "frames", "attempts", "sim_time_s")
TASK_ARRAYS = ("status", "reason", "seed", "params", "material", "betas", "verts", "uv", "sketches", "stats",
               "sim_count", "started_at", "finished_at")


def reason_codes() -> list[str]:
    """"" (none) then the drape's reasons, then the workflow's; append-only."""
    from garment_ops.drape.result import REASONS

    return [""] + list(REASONS) + list(WORKFLOW_REASONS)


def reason_texts() -> dict:
    from garment_ops.drape.result import REASONS

    return {**REASONS, **WORKFLOW_REASONS}


def stats_names() -> list[str]:
    from garment_ops.drape.result import Quality

    return list(TIMING_STATS) + [f"quality.{f.name}" for f in dataclasses.fields(Quality)]


def is_remote(url: str) -> bool:
    return "://" in url and not url.startswith("file://")


def normalise_url(url: str) -> str:
    """Local paths become absolute (a Ray job runs in a throwaway copy of the working dir)."""
    import os

    if is_remote(url):
        return url
    if url.startswith("file://"):
        url = url[len("file://"):]
    return os.path.abspath(os.path.expanduser(url))


NOT_WRITABLE_ERRNOS = (errno.EACCES, errno.EPERM, errno.EROFS)


def _local_checks(url: str, path: str, mode: str) -> None:
    """Refuse, before zarr touches it, a local store path that is a regular file,
    or a non-empty directory that is not a Zarr store (for writing)."""
    if os.path.lexists(path) and not os.path.isdir(path):
        raise GarmentError(f"the store {url} is a file, not a dataset store (a store is a directory)")
    if mode == "r" and not os.path.exists(os.path.join(path, "zarr.json")):
        raise GarmentError(f"no dataset store at {url}")
    if mode != "r" and os.path.isdir(path) and not os.path.exists(os.path.join(path, "zarr.json")):
        try:
            entries = os.listdir(path)
        except OSError as exc:
            raise GarmentError(f"the store at {url} cannot be read: {exc.strerror}") from None
        if entries:
            raise GarmentError(f"{url} is a directory with other files, not a dataset store: refusing to write into it")


def not_writable(url: str, exc: OSError) -> GarmentError:
    return GarmentError(f"the store at {url} is not writable ({exc.strerror or exc.__class__.__name__})")


@contextlib.contextmanager
def writing(url: str):
    """Turn a permission or read-only error of a store write into "the store is not
    writable" (zarr's own message names a temporary ``zarr.<hex>.partial`` file)."""
    try:
        yield
    except OSError as exc:
        if isinstance(exc, PermissionError) or exc.errno in NOT_WRITABLE_ERRNOS:
            raise not_writable(url, exc) from None
        if exc.errno == errno.ENOSPC:
            raise GarmentError(f"the store at {url} is on a full device") from None
        raise


def open_root(url: str, mode: str = "r", storage_options: dict | None = None):
    """The store's root group (mode "r", "r+" or "a"), or GarmentError: no store,
    a regular file, a foreign directory, unreadable or damaged root metadata,
    not writable."""
    import zarr

    path = normalise_url(url)
    if not is_remote(url):
        _local_checks(url, path, mode)
    kw = {"storage_options": storage_options} if storage_options and is_remote(url) else {}
    try:
        with writing(url):
            return zarr.open_group(store=path, mode=mode, zarr_format=3, **kw)
    except GarmentError:
        raise
    except FileNotFoundError:  # zarr's GroupNotFoundError / NodeNotFoundError are FileNotFoundErrors
        raise GarmentError(f"no dataset store at {url}") from None
    except (ValueError, KeyError, TypeError, UnicodeDecodeError) as exc:  # JSONDecodeError, zarr's metadata errors
        kind = type(exc).__name__
        if kind == "ContainsArrayError":
            raise GarmentError(f"{url} is a Zarr array, not a dataset store") from None
        raise GarmentError(f"the store at {url} is damaged: its root metadata (zarr.json) cannot be read "
                           f"({kind}: {one_line(str(exc), 120)})") from None


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None
    return x


def check_root(root, url: str = "the store") -> dict:
    """The root attributes of a dataset store, or GarmentError naming what is wrong:
    no garment-ops schema attributes (a foreign Zarr store), or another schema version."""
    try:
        attrs = dict(root.attrs)
    except Exception as exc:  # noqa: BLE001 - zarr decodes attributes lazily
        raise GarmentError(f"{url} is damaged: its attributes cannot be read ({type(exc).__name__})") from None
    if attrs.get("schema") != SCHEMA:
        raise GarmentError(f"{url} is not a garment dataset store (a Zarr store without the {SCHEMA!r} schema attribute)")
    version = attrs.get("schema_version")
    if version != SCHEMA_VERSION:
        if isinstance(version, int) and not isinstance(version, bool) and version > SCHEMA_VERSION:
            raise GarmentError(f"{url} has store schema_version {version}; this garment-ops reads version "
                               f"{SCHEMA_VERSION}: upgrade garment-ops")
        raise GarmentError(f"{url} has store schema_version {clip(version)}; this garment-ops reads version {SCHEMA_VERSION}")
    ident = attrs.get("identity")
    if not isinstance(ident, dict) or not isinstance(ident.get("garment_types"), list) or not isinstance(attrs.get("config"), dict):
        raise GarmentError(f"{url} is damaged: its root attributes lack the build identity or config")
    return attrs


def type_attrs(config, garment_type: str) -> dict:
    """Group attributes of one type: template, parameter and reason descriptions."""
    from garment_ops.patterns import GARMENTS, Material, specs, template
    from garment_ops.patterns.sample import reference_measurements
    from garment_ops.body import NUM_BETAS, BETA_BOUND

    tpl = template(garment_type, config.resolution)
    g = GARMENTS[garment_type]
    ref = g.build(g.params_cls(), reference_measurements())
    ref_uv = tpl.uv(tpl.map(ref))
    return _jsonable({
        "garment_type": garment_type,
        "resolution": config.resolution,
        "n_vertices": int(tpl.n_vertices),
        "n_faces": int(len(tpl.faces)),
        "template_faces": np.asarray(tpl.faces, np.int64),
        "template_uv": np.round(np.asarray(ref_uv, np.float64), 6),
        "template_uv_note": "UVs of the default pattern on the mean body; each sample's own UVs are in 'uv'",
        "vertex_panel": np.asarray(tpl.vertex_panel, np.int64),
        "param_names": [s.name for s in specs(g.params_cls)],
        "param_specs": [s.to_dict() for s in specs(g.params_cls)],
        "material_names": [s.name for s in specs(Material)],
        "material_specs": [s.to_dict() for s in specs(Material)],
        "beta_names": [f"b{k}" for k in range(NUM_BETAS)],
        "beta_bound": BETA_BOUND,
        "verts_unit": "m",
        "sketches": {"count": config.sketches_per_drape, "size": config.sketch_size, "white": 255,
                     "first_is_clean": True},
        "stats_names": stats_names(),
        "reason_codes": reason_codes(),
        "reason_texts": reason_texts(),
        "status_codes": list(STATUS_NAMES),
        "split_codes": ["train", "test"],
    })


def _create_arrays(grp, n: int, attrs: dict, config) -> None:
    for name, (shape, chunks, dtype, fill) in array_specs(n, attrs, config).items():
        grp.create_array(name, shape=shape, chunks=chunks, dtype=dtype, fill_value=fill)


def array_specs(n: int, attrs: dict, config) -> dict:
    """{array name: (shape, chunks, dtype, fill value)} of one type group of ``n`` samples."""
    d = len(attrs["param_names"])
    v = attrs["n_vertices"]
    a, s = config.sketches_per_drape, config.sketch_size
    k = len(attrs["stats_names"])
    spec = {
        "status": ((n,), (1,), "uint8", PENDING),
        "reason": ((n,), (1,), "uint8", 0),
        "seed": ((n,), (1,), "uint64", 0),
        "params": ((n, d), (1, d), "float64", math.nan),
        "material": ((n, 3), (1, 3), "float64", math.nan),
        "betas": ((n, 10), (1, 10), "float64", math.nan),
        "verts": ((n, v, 3), (1, v, 3), "float32", math.nan),
        "uv": ((n, v, 2), (1, v, 2), "float32", math.nan),
        "sketches": ((n, a, s, s), (1, a, s, s), "uint8", 255),
        "stats": ((n, k), (1, k), "float32", math.nan),
        "sim_count": ((n,), (1,), "int32", 0),
        "started_at": ((n,), (1,), "float64", math.nan),
        "finished_at": ((n,), (1,), "float64", math.nan),
        # written by the driver alone, before any task: larger chunks are safe
        "split": ((n,), (SPLIT_CHUNK,), "uint8", 0),
    }
    return spec


def prepare(config, url: str, code_version: str, storage_options: dict | None = None) -> dict:
    """Create or grow the store for ``config`` (driver only, before any task).

    A new store gets its groups, arrays and attributes; an existing one must
    have the same :meth:`~garment_ops.dataset.config.BuildConfig.identity`
    (else a :class:`GarmentError` says what differs); types with fewer samples
    than ``samples_per_type`` are resized (appended to) and their new splits
    written. Returns {type: samples allocated before}.
    """
    with writing(url):
        return _prepare(config, url, code_version, storage_options)


def _members(root) -> list[str]:
    try:
        return sorted(root.keys())
    except Exception:  # noqa: BLE001 - a damaged child: the root is not empty anyway
        return ["?"]


def _prepare(config, url: str, code_version: str, storage_options: dict | None) -> dict:
    from .specs import splits

    root = open_root(url, "a", storage_options)
    attrs = dict(root.attrs)
    before = {}
    if not attrs and _members(root):
        check_root(root, url)  # a foreign Zarr store: never written into
    if not attrs:
        root.attrs.update(_jsonable({
            "schema": SCHEMA, "schema_version": SCHEMA_VERSION, "config": config.to_dict(),
            "identity": config.identity(), "code_version": code_version, "created_at": time.time(),
            "builds": [],
        }))
    else:
        check_root(root, url)
        missing = [t for t in attrs["identity"]["garment_types"] if t not in root]
        if missing:
            raise GarmentError(f"the store at {url} lists {', '.join(missing)} but has no such group: it is damaged "
                               f"(garment dataset verify {url} --repair recreates it)")
        old = attrs.get("identity", {})
        new = _jsonable(config.identity())
        diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        # a grown type list is fine: new types get new groups
        if diff == ["garment_types"] and set(old["garment_types"]) <= set(new["garment_types"]):
            diff = []
        if diff:
            raise GarmentError(
                f"the store at {url} was built with another config ({', '.join(diff)} differ): "
                "use a new store, or the store's own config (garment dataset info --json shows it)"
            )
        cfg = dict(attrs["config"])
        cfg["samples_per_type"] = max(int(cfg.get("samples_per_type", 0)), config.samples_per_type)
        cfg["garment_types"] = list(dict.fromkeys(list(attrs["identity"]["garment_types"]) + list(config.garment_types)))
        ident = dict(attrs["identity"])
        ident["garment_types"] = cfg["garment_types"]
        root.attrs.update(_jsonable({"config": cfg, "identity": ident}))
    n = config.samples_per_type
    for t in config.garment_types:
        if t in root:
            grp = root[t]
            have = int(grp["status"].shape[0])
            before[t] = have
            if n > have:
                for name in TASK_ARRAYS + ("split",):
                    arr = grp[name]
                    arr.resize((n,) + tuple(arr.shape[1:]))
                grp["split"][have:n] = splits(config.seed, t, have, n, config.test_fraction)
        else:
            tattrs = type_attrs(config, t)
            grp = root.create_group(t, attributes=tattrs)
            _create_arrays(grp, n, tattrs, config)
            grp["split"][:] = splits(config.seed, t, 0, n, config.test_fraction)
            before[t] = 0
    return before


def update_root_attrs(url: str, values: dict, storage_options: dict | None = None) -> None:
    """Merge ``values`` into the root attributes through a fresh handle (driver only:
    a group handle writes all its cached attributes, so a stale one would undo others)."""
    with writing(url):
        open_root(url, "r+", storage_options).attrs.update(_jsonable(values))


def add_build_record(url: str, record: dict, storage_options: dict | None = None) -> None:
    """Append one build invocation's summary to the root attributes (driver only)."""
    with writing(url):
        root = open_root(url, "r+", storage_options)
        builds = list(root.attrs.get("builds", []))
        builds.append(_jsonable(record))
        root.attrs.update({"builds": builds[-100:]})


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


# ---------------------------------------------------------------- reading


def read_robust(arr, fill) -> tuple[np.ndarray, np.ndarray]:
    """(values, unreadable mask) of a 1-d array: read whole, or index by index
    when a chunk cannot be decoded (``fill`` where it cannot)."""
    n = int(arr.shape[0])
    try:
        return np.asarray(arr[:]), np.zeros(n, bool)
    except Exception:  # noqa: BLE001 - a corrupt or truncated chunk: any codec error
        pass
    out = np.full(n, fill, dtype=arr.dtype)
    bad = np.zeros(n, bool)
    for i in range(n):
        try:
            out[i] = arr[i]
        except Exception:  # noqa: BLE001
            bad[i] = True
    return out, bad


def read_status(grp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(status, reason, split) arrays of one type group (see :func:`read_status_robust`)."""
    status, reason, split, _ = read_status_robust(grp)
    return status, reason, split


def read_status_robust(grp) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(status, reason, split, unreadable): samples whose status, reason or split
    cannot be read are marked unreadable (their status reads as 255)."""
    status, b1 = read_robust(grp["status"], 255)
    reason, b2 = read_robust(grp["reason"], 0)
    split, b3 = read_robust(grp["split"], 0)
    bad = b1 | b2 | b3
    status = np.where(bad, 255, status).astype(np.uint8)
    return status, reason, split, bad


def code_name(codes: list, c) -> str:
    """The reason code's name; "?<c>" for a code this group does not define (damage)."""
    c = int(c)
    return codes[c] if 0 <= c < len(codes) else f"?{c}"


def summary(url: str, storage_options: dict | None = None, with_size: bool = True) -> dict:
    """Counts per type, status and split, failure reasons and sizes; ``problems``
    names what is wrong with the store (a missing group, unreadable samples)."""
    root = open_root(url, "r", storage_options)
    attrs = check_root(root, url)
    cfg = attrs.get("config", {})
    out: dict = {"store": url, "schema_version": attrs.get("schema_version"), "code_version": attrs.get("code_version"),
                 "seed": cfg.get("seed"), "resolution": cfg.get("resolution"), "types": {}, "problems": []}
    totals = {"samples": 0, "ok": 0, "failed": 0, "pending": 0, "unreadable": 0}
    listed = list(attrs["identity"]["garment_types"])
    config_only = [t for t in cfg.get("garment_types") or [] if isinstance(t, str) and t not in listed]
    for t in listed + config_only:
        if t not in root:
            whose = "the store's config lists" if t in config_only else "the store lists"
            out["problems"].append(f"{whose} {t} but has no {t} group")
            continue
        try:
            grp = root[t]
            status, reason, split, bad = read_status_robust(grp)
            codes = list(grp.attrs["reason_codes"])
            n_vertices, n_faces = int(grp.attrs["n_vertices"]), int(grp.attrs["n_faces"])
            sk_shape = tuple(grp["sketches"].shape)
        except Exception as exc:  # noqa: BLE001 - damaged group or array metadata
            out["problems"].append(f"the {t} group is damaged ({type(exc).__name__}: {one_line(str(exc), 100)})")
            continue
        failed = status == FAILED
        reasons: dict = {}
        for c in reason[failed]:
            name = code_name(codes, c)
            reasons[name] = reasons.get(name, 0) + 1
        per = {
            "samples": int(len(status)),
            "ok": int((status == OK).sum()),
            "failed": int(failed.sum()),
            "pending": int((status == PENDING).sum()),
            "unreadable": int(bad.sum()),
            "split": {
                name: {"samples": int(((split == k) & ~bad).sum()), "ok": int(((split == k) & (status == OK)).sum())}
                for k, name in enumerate(("train", "test"))
            },
            "failure_reasons": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
            "n_vertices": n_vertices,
            "n_faces": n_faces,
            "sketches_per_drape": int(sk_shape[1]),
            "sketch_size": int(sk_shape[2]),
        }
        if bad.any():
            out["problems"].append(f"{int(bad.sum())} {t} sample(s) unreadable (their status, reason or split chunk "
                                   "is damaged)")
        for k in totals:
            totals[k] += per[k]
        out["types"][t] = per
    if out["problems"]:
        out["problems"].append(f"garment dataset verify {url} checks every chunk; --repair marks damaged samples "
                               "for rebuilding")
    out["totals"] = totals
    if with_size:
        out["bytes"] = store_bytes(url, storage_options)
    return out


def store_bytes(url: str, storage_options: dict | None = None) -> int | None:
    """Bytes on disk (or in the bucket) of the store; None when it cannot be listed."""
    import os

    try:
        if not is_remote(url):
            total = 0
            for dirpath, _, files in os.walk(normalise_url(url)):
                for f in files:
                    total += os.path.getsize(os.path.join(dirpath, f))
            return total
        import fsspec

        fs, path = fsspec.core.url_to_fs(url, **(storage_options or {}))
        return int(fs.du(path))
    except (OSError, ValueError, ImportError):
        return None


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
