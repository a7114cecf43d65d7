"""Checking a dataset store chunk by chunk, and repairing it for the next build.

:func:`verify` reads every chunk of every sample array (in blocks of
:data:`~garment_ops.limits.VERIFY_BLOCK` samples, index by index where a block
fails) and reports each damaged sample with the arrays that are damaged:

- a chunk that does not decode (corrupt or truncated bytes, a codec error);
- for an ok sample, a chunk that is gone (reads as its fill value: NaN
  vertices, a blank sketch) although an ok sample always has it written;
- a status or reason that is not a known code;
- a missing type group or array, or array metadata that cannot be read.

With ``repair=True`` every damaged sample gets its damaged chunks rewritten
with the fill value and its status set to pending (reason none), so the next
build on the store simulates exactly those samples again and nothing else; a
missing group or array is recreated (all of its samples pending). The caller
holds the store's lease while repairing (``garment dataset verify --repair``
takes it). Pure: zarr and numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from garment_ops.errors import GarmentError
from garment_ops.limits import VERIFY_BLOCK, one_line

from . import store as S
from .samples import OK_MUST_BE_FINITE

ALL_ARRAYS = S.TASK_ARRAYS + ("split",)


@dataclass
class TypeReport:
    """What :func:`verify` found in one type group."""

    garment_type: str
    samples: int = 0
    damaged: dict = field(default_factory=dict)
    """{index: [damaged array names]}."""
    problems: list = field(default_factory=list)
    """Group-level damage: a missing group or array, unreadable metadata."""
    repaired: int = 0


@dataclass
class VerifyReport:
    store: str
    types: dict = field(default_factory=dict)
    chunks_read: int = 0
    repaired: bool = False

    @property
    def damaged(self) -> int:
        return sum(len(t.damaged) for t in self.types.values())

    @property
    def problems(self) -> list:
        return [p for t in self.types.values() for p in t.problems]

    @property
    def clean(self) -> bool:
        return not self.damaged and not self.problems

    def to_dict(self) -> dict:
        return {
            "store": self.store, "clean": self.clean, "damaged_samples": self.damaged, "chunks_read": self.chunks_read,
            "repaired": self.repaired, "problems": self.problems,
            "types": {t: {"samples": r.samples, "damaged": {str(i): v for i, v in sorted(r.damaged.items())},
                          "problems": r.problems, "repaired": r.repaired} for t, r in self.types.items()},
        }


def _config(attrs: dict):
    from .config import from_dict

    try:
        return from_dict(attrs["config"])
    except GarmentError as exc:
        raise GarmentError(f"cannot repair: the store's own config does not load ({exc})") from None


def _check_array(grp, name: str, n: int, status: np.ndarray | None, rep: TypeReport) -> int:
    """Read every chunk of ``grp[name]``; record damaged indices. Returns chunks read."""
    arr = grp[name]
    reads = 0
    ok_rows = None if status is None else status == S.OK
    for start in range(0, n, VERIFY_BLOCK):
        stop = min(n, start + VERIFY_BLOCK)
        try:
            block = np.asarray(arr[start:stop])
            reads += stop - start
            bad_rows: list[int] = []
        except Exception:  # noqa: BLE001 - a damaged chunk in the block: find it
            block = None
            bad_rows = []
            for i in range(start, stop):
                try:
                    np.asarray(arr[i])
                except Exception:  # noqa: BLE001
                    bad_rows.append(i)
                reads += 1
        for i in bad_rows:
            rep.damaged.setdefault(i, []).append(name)
        if block is None or ok_rows is None:
            continue
        # an ok sample always has these written: the fill value means a lost chunk
        ok = ok_rows[start:stop]
        if name in OK_MUST_BE_FINITE:
            flat = block.reshape(len(block), -1)
            lost = ok & ~np.all(np.isfinite(flat), axis=1)
        elif name == "sketches":
            lost = ok & np.all(block[:, 0].reshape(len(block), -1) == 255, axis=1)
        elif name == "sim_count":
            lost = ok & (block < 1)
        else:
            continue
        for i in np.flatnonzero(lost):
            rep.damaged.setdefault(start + int(i), []).append(name)
    return reads


def _recreate(grp_or_root, name: str, spec: tuple, *, group=False):
    shape, chunks, dtype, fill = spec
    return grp_or_root.create_array(name, shape=shape, chunks=chunks, dtype=dtype, fill_value=fill, overwrite=True)


def verify(url: str, storage_options: dict | None = None, repair: bool = False) -> VerifyReport:
    """Read every chunk of the store at ``url``; with ``repair`` mark damaged samples
    pending (see the module docstring). Raises GarmentError when the store itself
    cannot be opened (no store, a foreign or newer store, damaged root metadata)."""
    from .specs import splits

    mode = "r+" if repair else "r"
    root = S.open_root(url, mode, storage_options)
    attrs = S.check_root(root, url)
    report = VerifyReport(store=url, repaired=repair)
    config = None
    for t in attrs["identity"]["garment_types"]:
        rep = TypeReport(t)
        report.types[t] = rep
        if t not in root:
            rep.problems.append(f"the {t} group is missing")
            if repair:
                config = config or _config(attrs)
                with S.writing(url):
                    tattrs = S.type_attrs(config, t)
                    grp = root.create_group(t, attributes=tattrs, overwrite=True)
                    n = int(attrs["config"]["samples_per_type"])
                    S._create_arrays(grp, n, tattrs, config)
                    grp["split"][:] = splits(config.seed, t, 0, n, config.test_fraction)
                rep.samples = rep.repaired = n
            continue
        try:
            grp = root[t]
            gattrs = dict(grp.attrs)
            gattrs["n_vertices"], gattrs["param_names"], gattrs["stats_names"]  # noqa: B018 - must be there
        except Exception as exc:  # noqa: BLE001
            rep.problems.append(f"the {t} group's metadata cannot be read ({type(exc).__name__}: "
                                f"{one_line(str(exc), 80)}); a new store is needed")
            continue
        n = int(attrs["config"]["samples_per_type"])
        try:
            n = int(grp["status"].shape[0])
        except Exception:  # noqa: BLE001 - status missing: the config's count
            pass
        rep.samples = n
        missing = []
        for name in ALL_ARRAYS:
            try:
                a = grp[name]
                if int(a.shape[0]) != n:
                    raise GarmentError(f"{name} has {a.shape[0]} samples, not {n}")
            except Exception as exc:  # noqa: BLE001
                missing.append(name)
                rep.problems.append(f"the {t}/{name} array is missing or unreadable ({type(exc).__name__})")
        status = None
        if "status" not in missing and "reason" not in missing:
            status, bad_s = S.read_robust(grp["status"], 255)
            reason, bad_r = S.read_robust(grp["reason"], 0)
            report.chunks_read += 2 * n
            codes = list(gattrs.get("reason_codes", []))
            for i in np.flatnonzero(bad_s | (status >= len(S.STATUS_NAMES))):
                rep.damaged.setdefault(int(i), []).append("status")
            for i in np.flatnonzero(bad_r | (reason >= max(1, len(codes)))):
                rep.damaged.setdefault(int(i), []).append("reason")
            status = np.where(bad_s, 255, status)
        for name in ALL_ARRAYS:
            if name in missing or name in ("status", "reason"):
                continue
            report.chunks_read += _check_array(grp, name, n, status, rep)
        if missing:  # every sample of the type lost that array
            for i in range(n):
                rep.damaged.setdefault(i, []).extend(m for m in missing if m not in rep.damaged.get(i, []))
        if repair and (rep.damaged or missing):
            config = config or _config(attrs)
            with S.writing(url):
                _repair_type(grp, t, n, rep, missing, gattrs, config)
    return report


def _repair_type(grp, t: str, n: int, rep: TypeReport, missing: list, gattrs: dict, config) -> None:
    from .specs import splits

    specs = S.array_specs(n, gattrs, config)
    for name in missing:
        _recreate(grp, name, specs[name])
        if name == "split":
            grp["split"][:] = splits(config.seed, t, 0, n, config.test_fraction)
    split_chunks = set()
    for i, names in sorted(rep.damaged.items()):
        for name in set(names) - set(missing) - {"status", "reason"}:
            if name == "split":
                split_chunks.add(i // S.SPLIT_CHUNK)
                continue
            shape, _, dtype, fill = specs[name]
            grp[name][i] = np.full(shape[1:], fill, dtype=dtype) if len(shape) > 1 else fill
        grp["reason"][i] = 0
        grp["status"][i] = S.PENDING
        rep.repaired += 1
    for c in sorted(split_chunks):  # a split chunk holds many samples: rewrite it whole, from the specs
        a, b = c * S.SPLIT_CHUNK, min(n, (c + 1) * S.SPLIT_CHUNK)
        grp["split"][a:b] = splits(config.seed, t, a, b, config.test_fraction)


def format_report(r: VerifyReport, max_lines: int = 20) -> str:
    """A short text of a verify report."""
    lines = [f"verify {r.store}: read {r.chunks_read} chunks; "
             + ("clean" if r.clean else f"{r.damaged} damaged sample(s)")
             + (f"; repaired: {sum(t.repaired for t in r.types.values())} sample(s) marked pending" if r.repaired and not r.clean else "")]
    shown = 0
    for t, rep in r.types.items():
        for p in rep.problems:
            lines.append(f"  {p}")
        for i, names in sorted(rep.damaged.items()):
            if shown >= max_lines:
                break
            lines.append(f"  {t} #{i}: {', '.join(dict.fromkeys(names))}")
            shown += 1
    if r.damaged > shown:
        lines.append(f"  ... and {r.damaged - shown} more (--json lists all)")
    if not r.clean and not r.repaired:
        lines.append(f"run garment dataset verify {r.store} --repair to mark them pending; the next build simulates them again")
    elif not r.clean:
        lines.append("the next build on this store simulates the repaired samples again (and nothing else)")
    return "\n".join(lines)
