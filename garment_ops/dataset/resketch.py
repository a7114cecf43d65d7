"""Re-render a store's sketches from its stored drapes (``garment dataset resketch``).

A change to how sketches are drawn re-renders them, it does not re-simulate. Per type:

1. the driver (only it writes attributes) compares the group's sketch identity with
   today's, :func:`target_identity`; a type drawn by today's code is left alone;
2. otherwise it records a *resketching* identity (:func:`garment_ops.sketch.identity.resketching_identity`)
   with a pass number: from now on readers refuse the type (its array mixes framings);
3. one task per ok sample (:func:`resketch_sample`) reads the sample's drape, draws its
   sketches exactly as a build draws them (the same augment seeds, the group's
   ``template_faces``, the new config), writes its own ``sketches`` chunk, then its own
   marker ``resketch[i] = (pass, count)``: the pass that redrew it and how many times
   resketch has redrawn it -- one chunk per sample (one write: both or neither), like
   every array tasks write;
4. when every ok sample of the type carries the pass, the driver records the new identity.

An interrupted pass resumes where it stopped: samples whose marker carries the type's
pass are finished. A sample that cannot be drawn keeps its old sketch, its drape
and its status (a resketch never flips an ok sample to failed); it is reported as
``sketch_error`` and its type stays "being resketched" until a later run draws it.
Nothing else is written: drapes, status and every other array stay bit-identical.

Pure: zarr, numpy and fsspec (no Ray).
"""

from __future__ import annotations

import os
import stat
import time

import numpy as np

from garment_ops.errors import GarmentError

from . import store as S

MARKER = "resketch"
"""The per-sample marker: (N, 2) int32 (pass, count), one chunk per sample, (0, 0) = never."""


# ---------------------------------------------------------------- identities (driver)


def target_identity(grp) -> dict:
    """Today's identity at the group's sketch size: what a new build records."""
    from garment_ops.sketch import SketchConfig, sketch_identity

    return sketch_identity(SketchConfig(size=int(grp["sketches"].shape[2])))


def current_identity(grp) -> dict:
    from garment_ops.sketch.identity import identity_of_store

    return identity_of_store(dict(grp.attrs))


def ensure_markers(grp) -> None:
    """Create the marker arrays, or grow them with the group (driver only, before any task)."""
    n = int(grp["status"].shape[0])
    if MARKER not in grp:
        grp.create_array(MARKER, shape=(n, 2), chunks=(1, 2), dtype="int32", fill_value=0)
    elif int(grp[MARKER].shape[0]) < n:
        grp[MARKER].resize((n, 2))


def read_markers(grp) -> tuple[np.ndarray, np.ndarray]:
    """(pass, count) of every sample: the resketch pass that last redrew it and how many times
    resketch has redrawn it (zeros where the marker is missing or short)."""
    n = int(grp["status"].shape[0])
    a = np.zeros((n, 2), np.int32)
    if MARKER in grp:
        v = np.asarray(grp[MARKER][:])
        a[: len(v)] = v[:n]
    return a[:, 0].copy(), a[:, 1].copy()


def set_identity(grp, identity: dict) -> None:
    """Record ``identity`` as the group's sketch identity (driver only; nothing else changes)."""
    info = dict(grp.attrs.get("sketches", {}))
    info["identity"] = S._jsonable(identity)
    grp.attrs.update({"sketches": info})


# ---------------------------------------------------------------- one sample (task)


def render_sample_sketches(verts: np.ndarray, faces: np.ndarray, seed: int, n: int, config) -> np.ndarray:
    """(n, S, S) uint8: the sketches a build draws for a sample of ``seed`` (clean, then augmented)."""
    from garment_ops.sketch import render_sketch

    from .samples import sketch_to_uint8
    from .specs import augment_seeds

    return sketch_to_uint8(np.stack([render_sketch(verts, faces, config, augment_seed=a)
                                     for a in augment_seeds(int(seed), int(n))]))


def resketch_sample(grp, garment_type: str, index: int, pass_no: int, config, faces: np.ndarray,
                    build_seed: int) -> dict:
    """Redraw sample ``index``'s sketches with ``config`` and mark it done by pass ``pass_no``.

    Returns {"status": "resketched" | "skipped" | "sketch_error", "reason"?, "seconds"}.
    Writes the sample's own ``sketches`` chunk and markers only; on a failure nothing.
    """
    from .specs import sample_seed

    t0 = time.perf_counter()
    i = int(index)
    out = {"garment_type": garment_type, "index": i, "seconds": {}}
    mark = np.asarray(grp[MARKER][i])
    if int(mark[0]) == int(pass_no):  # a retried task whose first try got this far
        return {**out, "status": "skipped"}
    if int(grp["status"][i]) != S.OK:
        return {**out, "status": "skipped"}
    seed = int(grp["seed"][i])
    expect = sample_seed(int(build_seed), garment_type, i)
    try:
        if seed != expect:
            raise GarmentError(f"its stored seed {seed} is not the build's ({expect})")
        verts = np.asarray(grp["verts"][i], np.float32)
        if not np.isfinite(verts).all():
            raise GarmentError("its stored drape has non-finite vertices")
        n = int(grp["sketches"].shape[1])
        t1 = time.perf_counter()
        sketches = render_sample_sketches(verts, faces, seed, n, config)
        out["seconds"]["sketch"] = time.perf_counter() - t1
    except (GarmentError, ValueError, IndexError) as exc:
        return {**out, "status": "sketch_error", "reason": f"{type(exc).__name__}: {exc}"}
    t1 = time.perf_counter()
    grp["sketches"][i] = sketches
    grp[MARKER][i] = np.array([int(pass_no), int(mark[1]) + 1], np.int32)  # last: the sample is finished
    out["seconds"]["write"] = time.perf_counter() - t1
    out["seconds"]["task"] = time.perf_counter() - t0
    return {**out, "status": "resketched"}


# ---------------------------------------------------------------- checks and the copy (driver)


def check_writable(url: str) -> None:
    """GarmentError when a local store, or the folder its lease goes in, is read-only:
    no write permission, or no write bit for anyone (which we honour even as root)."""
    if S.is_remote(url):
        return
    path = S.normalise_url(url)
    dirs = [path, os.path.dirname(path.rstrip("/")) or "/"]
    try:
        dirs += [os.path.join(path, d) for d in sorted(os.listdir(path)) if os.path.isdir(os.path.join(path, d))]
    except OSError:
        pass
    for d in dirs:
        try:
            mode = os.stat(d).st_mode
        except OSError:
            continue
        if not (mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH)) or not os.access(d, os.W_OK):
            what = "the store" if d == path else ("the folder it lies in" if d == dirs[1] else "its folder")
            raise GarmentError(f"the store at {url} is read-only ({what} {d} has no write permission): resketch "
                               f"a copy with --out URL, or make it writable (chmod -R u+w) if it is yours")


COPY_MARK = ".garment-copy-in-progress"


def copy_store(src: str, dst: str, storage_options: dict | None = None) -> str:
    """Copy the store at ``src`` to ``dst`` (a local path or an fsspec URL); the root
    ``zarr.json`` goes last, so an interrupted copy is not a store and is redone.

    Returns "copied", or "resumed" when ``dst`` already holds a finished copy of the same
    dataset (an earlier resketch with this ``--out``, interrupted). Refuses any other
    existing ``dst`` that is not empty."""
    import json

    so = storage_options or {}
    sfs, spath = _fs(src, so)
    dfs, dpath = _fs(dst, so)
    spath, dpath = spath.rstrip("/"), dpath.rstrip("/")
    mark = f"{dpath}/{COPY_MARK}"
    if dfs.exists(dpath):
        if dfs.exists(f"{dpath}/zarr.json") and not dfs.exists(mark):
            try:
                theirs = json.loads(dfs.cat_file(f"{dpath}/zarr.json")).get("attributes", {})
                ours = json.loads(sfs.cat_file(f"{spath}/zarr.json")).get("attributes", {})
            except (OSError, ValueError) as exc:
                raise GarmentError(f"--out {dst} exists and cannot be read ({type(exc).__name__})") from None
            if (theirs.get("schema") == S.SCHEMA and theirs.get("created_at") == ours.get("created_at")
                    and theirs.get("identity") == ours.get("identity")):
                return "resumed"
            raise GarmentError(f"--out {dst} already holds another store: give a new URL")
        if not dfs.exists(mark) and (not dfs.isdir(dpath) or dfs.ls(dpath)):
            raise GarmentError(f"--out {dst} exists and is not empty: give a new URL")
    dfs.makedirs(dpath, exist_ok=True)
    dfs.pipe_file(mark, json.dumps({"from": src, "at": time.time()}).encode())
    files = sorted(sfs.find(spath))
    root_meta = f"{spath}/zarr.json"
    for f in [f for f in files if f != root_meta] + [root_meta]:
        rel = f[len(spath) + 1:]
        if rel == COPY_MARK:
            continue
        target = f"{dpath}/{rel}"
        if "/" in rel:
            dfs.makedirs(target.rsplit("/", 1)[0], exist_ok=True)
        dfs.pipe_file(target, sfs.cat_file(f))
    dfs.rm_file(mark)
    return "copied"


def _fs(url: str, storage_options: dict):
    import fsspec

    if S.is_remote(url):
        return fsspec.core.url_to_fs(url, **storage_options)
    return fsspec.filesystem("file"), S.normalise_url(url)
