"""What a dataset store holds: counts per type, status and split, failure reasons,
sizes, and the problems found on the way (``garment dataset info``).
Pure: zarr and numpy only (fsspec for a remote store's size).
"""

from __future__ import annotations

from garment_ops.limits import one_line
from garment_ops.sketch.identity import framing_name, identity_of_store

from .store import FAILED, OK, PENDING, check_root, code_name, is_remote, normalise_url, open_root, read_status_robust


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
            sk_ident = identity_of_store(dict(grp.attrs))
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
            "sketch_framing": framing_name(sk_ident),
            "sketch_version": sk_ident.get("version"),
        }
        if per["sketch_framing"] == "in progress":
            out["problems"].append(f"the {t} sketches are being resketched (they mix two framings): run "
                                   f"garment dataset resketch {url} to finish")
        if bad.any():
            out["problems"].append(f"{int(bad.sum())} {t} sample(s) unreadable (their status, reason or split chunk "
                                   "is damaged)")
        for k in totals:
            totals[k] += per[k]
        out["types"][t] = per
    if any("being resketched" not in p for p in out["problems"]):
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
