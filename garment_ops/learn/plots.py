"""Pictures of a trained model for run review: loss curves, error histograms, latent
interpolations drawn as sketches, and the Siamese embedding against HOG distances.
Pure matplotlib (Agg) + numpy; each function writes one PNG and returns its path."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .data import Samples
from .model import GarmentModel


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def loss_curves(history: list[dict], path: str | Path, title: str = "") -> Path:
    """Each loss term per epoch, train (solid) and validation (dashed), log scale."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    ep = [h["epoch"] for h in history]
    for k, c in zip(("p_from_s", "m_from_s", "m_from_p", "p_from_p", "direct_s2m"), ("C0", "C1", "C2", "C3", "C7")):
        if f"train_{k}" in history[0]:
            ax.plot(ep, [h[f"train_{k}"] for h in history], c, label=f"{k} train")
        if f"val_{k}" in history[0]:
            ax.plot(ep, [h[f"val_{k}"] for h in history], c + "--", label=f"{k} val")
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("mean squared error")
    ax.set_title(title or "loss terms")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def error_histograms(errors: dict[str, np.ndarray], path: str | Path, title: str = "") -> Path:
    """Histograms of per-sample mean vertex errors (mm), one per method."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    hi = max(float(np.max(v)) for v in errors.values() if len(v))
    bins = np.linspace(0, hi * 1.05 + 1e-9, 25)
    for name, v in errors.items():
        ax.hist(v, bins=bins, alpha=0.5, label=f"{name} (mean {np.mean(v):.1f} mm)")
    ax.set_xlabel("mean vertex error per drape (mm)")
    ax.set_ylabel("drapes")
    ax.set_title(title or "sketch -> mesh error")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def interpolation_strip(model: GarmentModel, sketch_a: np.ndarray, sketch_b: np.ndarray, path: str | Path,
                        steps: int = 7) -> Path:
    """Interpolate the latent codes of two sketches and draw each decoded mesh as a sketch."""
    from garment_ops.sketch import render_sketch

    za, zb = model.encode_sketch(np.stack([sketch_a, sketch_b]))
    ts = np.linspace(0.0, 1.0, steps)
    preds = model.decode(np.stack([(1 - t) * za + t * zb for t in ts]))
    cfg = model.sketch_config()
    plt = _plt()
    fig, axes = plt.subplots(1, steps + 2, figsize=(1.6 * (steps + 2), 2.0), dpi=110)
    for ax, img, label in ((axes[0], sketch_a, "input A"), (axes[-1], sketch_b, "input B")):
        ax.imshow(np.asarray(img, np.float32) / (255.0 if np.asarray(img).dtype == np.uint8 else 1.0), cmap="gray", vmin=0, vmax=1)
        ax.set_title(label, fontsize=7)
    for ax, t, p in zip(axes[1:-1], ts, preds):
        ax.imshow(render_sketch(p.verts, model.template.faces, cfg), cmap="gray", vmin=0, vmax=1)
        ax.set_title(f"t = {t:.2f}", fontsize=7)
    for ax in axes:
        ax.axis("off")
    fig.suptitle(f"{model.garment_type}: decoded latent interpolation", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def style_scatter(style_d: np.ndarray, hog_d: np.ndarray, path: str | Path, title: str = "") -> Path:
    """Siamese embedding distance against HOG distance of the sketches, one dot per pair."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.5, 4.5), dpi=110)
    ax.scatter(hog_d, style_d, s=4, alpha=0.4)
    if len(hog_d) > 1 and np.std(hog_d) > 0 and np.std(style_d) > 0:
        r = float(np.corrcoef(hog_d, style_d)[0, 1])
        ax.set_title((title + " " if title else "") + f"r = {r:.3f}", fontsize=9)
    lim = max(float(np.max(hog_d, initial=0)), float(np.max(style_d, initial=0))) * 1.05
    ax.plot([0, lim], [0, lim], "k--", lw=0.8)
    ax.set_xlabel("HOG distance of the sketches / median")
    ax.set_ylabel("style embedding distance")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def review_plots(model: GarmentModel, history: list[dict], test: Samples, errors: dict[str, np.ndarray],
                 directory: str | Path) -> list[Path]:
    """All review pictures of one type's model into ``directory``."""
    from .train import hog_distance_matrix, style_distances

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    t = model.garment_type
    out = [loss_curves(history, d / f"{t}_loss_curves.png", f"{t}: loss terms"),
           error_histograms(errors, d / f"{t}_error_histograms.png", f"{t}: sketch -> mesh error (test)")]
    if len(test) >= 2 and test.sketches is not None:
        out.append(interpolation_strip(model, test.sketches[0, 0], test.sketches[-1, 0], d / f"{t}_interpolation.png"))
        from .features import hog_features

        iu = np.triu_indices(len(test), 1)
        scale = float(model.meta.get("style_hog_scale", 1.0))
        hd = hog_distance_matrix(*(2 * [hog_features(test.sketches[:, 0])]))[iu] / scale
        sd = style_distances(model, model.m_target(test.verts))[iu]
        out.append(style_scatter(sd, hd, d / f"{t}_style_vs_hog.png", f"{t}:"))
    return out
