"""Run-review assets of a build: a contact sheet of random drapes with their
sketches, and the list of failures. Pure (zarr, numpy, matplotlib)."""

from __future__ import annotations

import numpy as np

from . import store as S


def failures(url: str, storage_options: dict | None = None) -> list[dict]:
    """Every failed sample: type, index, reason, its meaning and the quality figures."""
    root = S.open_root(url, "r", storage_options)
    attrs = S.check_root(root)
    out = []
    for t in attrs["identity"]["garment_types"]:
        if t not in root:
            continue
        grp = root[t]
        status, reason, _ = S.read_status(grp)
        idx = np.flatnonzero(status == S.FAILED)
        codes, texts = grp.attrs["reason_codes"], grp.attrs["reason_texts"]
        names = grp.attrs["stats_names"]
        for i in idx.tolist():
            row = np.asarray(grp["stats"][i])
            r = codes[int(reason[i])]
            out.append({
                "garment_type": t, "index": int(i), "seed": int(grp["seed"][i]), "reason": r,
                "reason_text": texts.get(r, ""),
                "stats": {k: float(v) for k, v in zip(names, row) if np.isfinite(v)},
            })
    return out


def _front_view(ax, verts: np.ndarray, faces: np.ndarray) -> None:
    from matplotlib.collections import PolyCollection

    v = np.asarray(verts, np.float64)
    f = np.asarray(faces, np.int64)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    light = np.array([0.3, -1.0, 0.5]) / np.linalg.norm([0.3, -1.0, 0.5])
    lam = np.abs(n @ light)
    cols = np.clip(np.array([0.25, 0.45, 0.85])[None] * (0.35 + 0.65 * lam[:, None]), 0, 1)
    order = np.argsort(-v[f].mean(axis=1)[:, 1], kind="stable")  # far (+y) first
    ax.add_collection(PolyCollection(v[f[order]][:, :, [0, 2]], facecolors=cols[order], edgecolors="none"))
    ax.set_xlim(v[:, 0].min() - 0.03, v[:, 0].max() + 0.03)
    ax.set_ylim(v[:, 2].min() - 0.03, v[:, 2].max() + 0.03)
    ax.set_aspect("equal")


def contact_sheet(url: str, path, n: int = 8, seed: int = 0, storage_options: dict | None = None) -> int:
    """Write a PNG of up to ``n`` random drapes (ok ones first choice) with their
    sketches, one row each. Returns the number of rows drawn (0: nothing to draw)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root = S.open_root(url, "r", storage_options)
    attrs = S.check_root(root)
    pool = {S.OK: [], S.FAILED: []}
    for t in attrs["identity"]["garment_types"]:
        if t in root:
            status, _, _ = S.read_status(root[t])
            for st in pool:
                pool[st] += [(t, int(i)) for i in np.flatnonzero(status == st)]
    rng = np.random.default_rng(seed)
    picks = []
    for st in (S.OK, S.FAILED):
        cand = pool[st]
        if cand and len(picks) < n:
            take = rng.choice(len(cand), size=min(n - len(picks), len(cand)), replace=False)
            picks += [cand[k] + (st,) for k in sorted(take)]
    rows = []
    for t, i, st in picks:
        grp = root[t]
        verts = np.asarray(grp["verts"][i])
        if not np.all(np.isfinite(verts)):
            continue
        reason = grp.attrs["reason_codes"][int(grp["reason"][i])]
        rows.append((t, i, st, reason, verts, np.asarray(grp.attrs["template_faces"]), np.asarray(grp["sketches"][i])))
    if not rows:
        return 0
    a = max(r[6].shape[0] for r in rows)
    fig, axes = plt.subplots(len(rows), 1 + a, figsize=(2.2 * (1 + a), 2.4 * len(rows)), dpi=90, squeeze=False)
    for ax_row, (t, i, st, reason, verts, faces, sk) in zip(axes, rows):
        _front_view(ax_row[0], verts, faces)
        label = f"{t} #{i}" + ("" if st == S.OK else f" failed: {reason}")
        ax_row[0].set_title(label, fontsize=8)
        for k, ax in enumerate(ax_row[1:]):
            if k < sk.shape[0]:
                ax.imshow(sk[k], cmap="gray", vmin=0, vmax=255)
                ax.set_title("clean" if k == 0 else f"augmented {k}", fontsize=7)
        for ax in ax_row:
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return len(rows)
