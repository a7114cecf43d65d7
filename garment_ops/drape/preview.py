"""Preview picture: front and side views of the shaded garment on the body."""

from __future__ import annotations

import numpy as np


def _shade(v: np.ndarray, f: np.ndarray, view: np.ndarray, base: np.ndarray, two_sided: bool) -> np.ndarray:
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    light = -view + np.array([0.3, 0.0, 0.5])
    light /= np.linalg.norm(light)
    lam = n @ light
    lam = np.abs(lam) if two_sided else np.clip(lam, 0.0, 1.0)
    c = base[None, :] * (0.35 + 0.65 * lam[:, None])
    return np.clip(c, 0.0, 1.0)


def render_preview(
    path,
    garment_verts: np.ndarray,
    garment_faces: np.ndarray,
    body_verts: np.ndarray,
    body_faces: np.ndarray,
    *,
    title: str = "",
) -> None:
    """Write a PNG with a front view (from -y) and a side view (from +x, the
    model's left) of the garment (blue) on the body (grey). Painter's algorithm
    over flat-shaded triangles; metres in, picture out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    gv = np.asarray(garment_verts, np.float64)
    bv = np.asarray(body_verts, np.float64)
    gf = np.asarray(garment_faces, np.int64)
    bf = np.asarray(body_faces, np.int64)
    fig, axes = plt.subplots(1, 2, figsize=(8, 6), dpi=110)
    views = (("front", np.array([0.0, 1.0, 0.0]), (0, 2), 1, 1.0), ("side (model's left)", np.array([-1.0, 0.0, 0.0]), (1, 2), 0, -1.0))
    for ax, (name, view, (a, b), depth_axis, flip) in zip(axes, views):
        verts = np.concatenate([bv, gv])
        faces = np.concatenate([bf, gf + len(bv)])
        cols = np.concatenate([
            _shade(bv, bf, view, np.array([0.80, 0.76, 0.72]), False),
            _shade(gv, gf, view, np.array([0.25, 0.45, 0.85]), True),
        ])
        # depth along the view direction: draw far faces first
        depth = verts[faces].mean(axis=1) @ view
        depth[len(bf):] -= 0.01  # cloth lies on the skin: let it win depth ties
        order = np.argsort(-depth, kind="stable")
        tri2d = verts[faces[order]][:, :, [a, b]].copy()
        if flip < 0:
            tri2d[:, :, 0] *= -1.0
        pc = PolyCollection(tri2d, facecolors=cols[order], edgecolors="none", antialiased=False)
        ax.add_collection(pc)
        xy = verts[:, [a, b]].copy()
        if flip < 0:
            xy[:, 0] *= -1
        ax.set_xlim(xy[:, 0].min() - 0.05, xy[:, 0].max() + 0.05)
        ax.set_ylim(xy[:, 1].min() - 0.05, xy[:, 1].max() + 0.05)
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=9)
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
