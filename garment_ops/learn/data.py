"""What learning reads from a dataset store: the ok samples of one garment type, split.

Only samples with status ok are used. The store's own split decides train and test; a
validation part (for early stopping) is drawn from the train split by a seeded
permutation, so the same seed gives the same parts. Garment parameters are read in
today's definitions: a store of an older one (``params_version``, absent: 1) has its
values migrated on reading (:func:`garment_ops.patterns.migrate_params`, with each
sample's body) and its parameter specs replaced by today's. Pure: zarr and numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from garment_ops.dataset import store as S
from garment_ops.errors import GarmentError
from garment_ops.sketch.identity import check_complete, identity_of_store

SPLITS = ("train", "val", "test", "all")


@dataclass(frozen=True)
class TypeIndex:
    """The sample indices of one type of one store, by part."""

    url: str
    garment_type: str
    train: np.ndarray
    """ok samples of the train split outside the validation part (int64)."""
    val: np.ndarray
    """ok samples of the train split held out for early stopping."""
    test: np.ndarray
    """ok samples of the test split."""
    n_samples: int
    n_ok: int
    attrs: dict
    """The type group's attributes (template, parameter specs, ...)."""
    root_attrs: dict

    def part(self, name: str) -> np.ndarray:
        """Indices of "train", "val", "test", "train+val" or "all" (every ok sample)."""
        if name == "all":
            return np.sort(np.concatenate([self.train, self.val, self.test]))
        if name == "train+val":
            return np.sort(np.concatenate([self.train, self.val]))
        if name not in ("train", "val", "test"):
            raise GarmentError(f"unknown split {name!r}: use one of train, val, test, all")
        return getattr(self, name)

    def identity(self) -> dict:
        """What a run records about the data it learnt from."""
        cfg = self.root_attrs.get("config", {})
        return {"store": self.url, "code_version": self.root_attrs.get("code_version"), "seed": cfg.get("seed"),
                "resolution": self.attrs.get("resolution"), "samples": self.n_samples, "ok": self.n_ok,
                "train": int(len(self.train)), "val": int(len(self.val)), "test": int(len(self.test)),
                "n_vertices": int(self.attrs.get("n_vertices", 0)), "sketch": identity_of_store(self.attrs)}


def type_group(url: str, garment_type: str, storage_options: dict | None = None):
    """(root attrs, the type's group) of a dataset store, with clear errors."""
    root = S.open_root(url, "r", storage_options)
    attrs = S.check_root(root)
    types = list(root.group_keys())
    if garment_type not in types:
        have = ", ".join(sorted(types)) or "no garment types"
        raise GarmentError(f"the store at {url} has no {garment_type!r} samples; it has {have}")
    grp = root[garment_type]
    check_complete(identity_of_store(dict(grp.attrs)), url, f"its {garment_type} sketches")
    return attrs, grp


def current_param_attrs(attrs: dict) -> dict:
    """A type group's attributes with the parameter specs of today's definitions (the
    same dict when the store already holds them); ``params_migrated_from`` records the
    stored definition when it was older."""
    from garment_ops.patterns import PARAMS_VERSION, garment, specs
    from garment_ops.patterns.migrate import check_version

    version = check_version(attrs.get("params_version", 1), f"the store's {attrs.get('garment_type', '?')} params_version")
    if version == PARAMS_VERSION:
        return attrs
    sp = specs(garment(attrs["garment_type"]).params_cls)
    return {**attrs, "param_names": [s.name for s in sp], "param_specs": [s.to_dict() for s in sp],
            "params_version": PARAMS_VERSION, "params_migrated_from": version}


def current_params(attrs: dict, params: np.ndarray, betas: np.ndarray) -> np.ndarray:
    """(n, d) stored parameters (in ``attrs["param_names"]`` order) -> today's definitions,
    in today's parameter order."""
    from garment_ops.patterns import PARAMS_VERSION, garment, migrate_params
    from garment_ops.patterns.params import names as field_names

    version = attrs.get("params_version", 1)
    t = attrs["garment_type"]
    stored = list(attrs["param_names"])
    if version != PARAMS_VERSION and len(params):
        params = migrate_params(t, stored, params, betas, version)
    order = [stored.index(n) for n in field_names(garment(t).params_cls)]
    return np.asarray(params, np.float64)[:, order] if len(params) else np.asarray(params, np.float64)


def index_store(url: str, garment_type: str, *, val_fraction: float = 0.1, seed: int = 0,
                storage_options: dict | None = None, max_train: int | None = None) -> TypeIndex:
    """Index the ok samples of one type. ``max_train`` keeps only the first that many
    training samples of a seeded order (learning curves)."""
    url = S.normalise_url(url)
    root_attrs, grp = type_group(url, garment_type, storage_options)
    status, _, split = S.read_status(grp)
    ok = status == S.OK
    if not ok.any():
        counts = {name: int((status == code).sum()) for code, name in enumerate(S.STATUS_NAMES)}
        raise GarmentError(f"the store at {url} has no ok {garment_type} samples to learn from "
                           f"({', '.join(f'{v} {k}' for k, v in counts.items())})")
    train_all = np.flatnonzero(ok & (split == 0))
    test = np.flatnonzero(ok & (split == 1))
    rng = np.random.default_rng([int(seed), 0x5EED])
    perm = rng.permutation(train_all)
    n_val = int(round(val_fraction * len(perm))) if len(perm) >= 10 else 0
    val, train = np.sort(perm[:n_val]), perm[n_val:]
    if max_train is not None:
        train = train[: max(2, int(max_train))]
    return TypeIndex(url, garment_type, np.sort(train).astype(np.int64), val.astype(np.int64), test.astype(np.int64),
                     int(len(status)), int(ok.sum()), current_param_attrs(dict(grp.attrs)), root_attrs)


@dataclass
class Samples:
    """Arrays of some samples of one type (in the order of ``index``)."""

    index: np.ndarray
    params: np.ndarray
    """(n, d_G) garment parameters in their units, today's definitions (see the module docstring)."""
    material: np.ndarray
    """(n, 3) stretch N/m, bend N*m, shear N/m."""
    betas: np.ndarray
    """(n, 10)."""
    verts: np.ndarray
    """(n, V, 3) float32 metres."""
    sketches: np.ndarray | None = None
    """(n, A, S, S) uint8, white = 255; A views: 0 clean, then augmented."""
    sketch_identity: dict | None = None
    """What drew the sketches (:mod:`garment_ops.sketch.identity`); None without sketches."""

    def __len__(self) -> int:
        return int(len(self.index))

    def subset(self, rows: np.ndarray) -> "Samples":
        return Samples(self.index[rows], self.params[rows], self.material[rows], self.betas[rows], self.verts[rows],
                       None if self.sketches is None else self.sketches[rows], self.sketch_identity)


def read_samples(url: str, garment_type: str, index: np.ndarray, *, sketches: bool = True,
                 storage_options: dict | None = None) -> Samples:
    """Read the arrays of ``index`` (each sample is its own chunk: a shard reads only its own)."""
    _, grp = type_group(S.normalise_url(url), garment_type, storage_options)
    idx = np.asarray(index, np.int64)

    def take(name):
        arr = grp[name]
        if len(idx) == 0:
            return np.zeros((0,) + tuple(arr.shape[1:]), arr.dtype)
        return np.asarray(arr.oindex[(idx,) + (slice(None),) * (arr.ndim - 1)])

    betas = take("betas")
    out = Samples(idx, take("params"), take("material"), betas, take("verts").astype(np.float32),
                  take("sketches") if sketches else None, identity_of_store(dict(grp.attrs)) if sketches else None)
    if not (np.isfinite(out.verts).all() and np.isfinite(out.params).all() and np.isfinite(out.betas).all()):
        bad = idx[~(np.isfinite(out.verts).all((1, 2)) & np.isfinite(out.params).all(1))]
        raise GarmentError(f"{garment_type} samples {bad[:5].tolist()} of {url} are marked ok but hold NaN values "
                           "(a damaged store: rebuild those samples)")
    out.params = current_params(dict(grp.attrs), out.params, out.betas)
    return out
