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
ranges and units, the parameters' definition (``params_version``: absent in stores
of definition 1, see :mod:`garment_ops.patterns.migrate`), the reason codes, the
resolved config and the code version.

Here: the schema, opening and checking a store, creating and growing it, and
reading the status arrays. One sample's writes and reads are in
:mod:`garment_ops.dataset.samples`; the store's summary in :mod:`garment_ops.dataset.info`.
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
                "frames", "attempts", "sim_time_s", "drape_cpu_seconds")
"""Per-sample stats before the quality figures; ``*_seconds`` are wall seconds except
``drape_cpu_seconds`` (the drape's CPU seconds, what its budget counts). Each store keeps
its own ``stats_names``, and writes and reads go by name: a store made before a stat was
added keeps its columns and leaves the new stat out."""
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
    from garment_ops.patterns import GARMENTS, PARAMS_VERSION, Material, specs, template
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
        "params_version": PARAMS_VERSION,
        "material_names": [s.name for s in specs(Material)],
        "material_specs": [s.to_dict() for s in specs(Material)],
        "beta_names": [f"b{k}" for k in range(NUM_BETAS)],
        "beta_bound": BETA_BOUND,
        "verts_unit": "m",
        "sketches": {"count": config.sketches_per_drape, "size": config.sketch_size, "white": 255,
                     "first_is_clean": True, "identity": _sketch_identity(config.sketch_size)},
        "stats_names": stats_names(),
        "reason_codes": reason_codes(),
        "reason_texts": reason_texts(),
        "status_codes": list(STATUS_NAMES),
        "split_codes": ["train", "test"],
    })


def _sketch_identity(size: int) -> dict:
    from garment_ops.sketch import SketchConfig, sketch_identity

    return sketch_identity(SketchConfig(size=int(size)))


def sketch_config_of_group(grp):
    """The SketchConfig that drew (and draws more of) a type group's sketches.

    A store from before sketch identities were recorded drew with the fit rule, and a
    build that grows it keeps drawing that way, so one array never mixes framings.
    """
    from garment_ops.sketch import identity_of_store, sketch_config_of

    return sketch_config_of(identity_of_store(dict(grp.attrs)))


def refuse_if_resketching(root, url: str) -> None:
    """GarmentError when a type of the store is half re-rendered by ``garment dataset
    resketch`` (its sketches mix two framings: nothing may draw more into it or learn from it)."""
    from garment_ops.sketch.identity import check_complete, identity_of_store

    for t in sorted(root.group_keys()):
        check_complete(identity_of_store(dict(root[t].attrs)), url, f"its {t} sketches")


def refuse_if_resketching_at(url: str, storage_options: dict | None = None) -> None:
    """:func:`refuse_if_resketching` for the store at ``url``, when there is one."""
    try:
        root = open_root(url, "r", storage_options)
    except GarmentError:  # no store yet (prepare creates it) or one prepare refuses itself
        return
    if dict(root.attrs):
        refuse_if_resketching(root, url)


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
    from garment_ops.patterns import PARAMS_VERSION

    for t in config.garment_types:
        if t in root:
            grp = root[t]
            pv = grp.attrs.get("params_version", 1)
            if pv != PARAMS_VERSION:
                raise GarmentError(
                    f"the store at {url} holds {t} parameters of definition {clip(pv)}; this code samples "
                    f"definition {PARAMS_VERSION} (garment_ops.patterns.migrate): build a new store"
                )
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
