"""A closed-form style metric: a linear map, fitted by ridge regression to the HOG descriptors
of the clean sketches, whose distances are predicted sketch (HOG) distances.

The Siamese 𝒢 of :mod:`.train` fits pair distances of training drapes very well (Pearson 0.97-0.98
with their HOG distances) but less so on validation pairs. A linear map cannot be driven to zero
along a direction unless that direction leaves the predicted sketch unchanged, and a ridge fit
whose penalty is chosen by cross-validation generalises. Measured on the candidate models of
train-v2-body (train part / validation part, Pearson correlation of distances over pairs):

    ============  ===============  ==============  ====================  ==============
    type          Siamese on the   Siamese on the  params map            mesh map
                  simulated mesh   predicted mesh  (P)                   (predicted M)
    ============  ===============  ==============  ====================  ==============
    shirt         0.980 / 0.794    0.873 / 0.842   0.806 / 0.781         0.834 / 0.788
    skirt         0.968 / 0.892    0.770 / 0.825   0.693 / 0.741         0.750 / 0.779
    kimono        0.983 / 0.809    0.942 / 0.905   0.889 / 0.865         0.898 / 0.873
    ============  ===============  ==============  ====================  ==============

The maps keep their training figure on validation pairs; the Siamese network does not on
simulated meshes, but retargeting applies it to the model's *predicted* meshes, where it
generalises too and is the better correlated of the three (validation 0.83-0.91). In the
simulated check (:mod:`.retarget`) the maps alone won fewer skirts than the Siamese network,
so retargeting's default stays the network; the maps are its alternatives ("params", "mesh",
and "both" beside the network).

Two spaces, chosen per call (both fitted at the end of training, or afterwards from a model
and its store with ``python -m workflows.style_map``):

- ``params``: x = P in unit space ((G, material, B) in [0, 1]^p). The map is the least-squares
  linear prediction of the simulated sketch's HOG from the design and its body, so its
  body columns are the part of a HOG difference that a body change explains on average over
  the simulated training drapes (each design is on one body, but the bodies vary across
  designs: the ridge separates what the body does from what the design does).
- ``mesh``: x = the model's *predicted* M (scaled PCA coefficients of f_L2M(f_P2L(P))) of the
  training designs, mapped to their simulated sketches' HOG: the model's own predictions, so
  its systematic error is part of what the map learns.

Embedding e(x) = (x - x_mean) @ proj with proj = U S / scale from the SVD of the ridge weights
W (d, 6084) = U S V^T: |e(x) - e(x')| = |(x - x') W| / scale exactly, the predicted HOG distance
divided by the median HOG distance of two training sketches (the Siamese metric's unit).

Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from garment_ops.errors import GarmentError

from .ridge import fit_ridge_cv

SPACES = ("params", "mesh")
FILE = "style_maps.npz"
"""Where :meth:`GarmentModel.save` writes the maps (a model without the file has none)."""
MAX_PAIRS = 40_000
"""Pairs the correlation figures sample (all pairs of fewer than ~280 drapes)."""


@dataclass
class StyleMap:
    """A linear style embedding of one space (see the module docstring)."""

    space: str
    """"params" (x = (p,) unit P) or "mesh" (x = (k,) scaled PCA coefficients)."""
    x_mean: np.ndarray
    """(d,) float64."""
    proj: np.ndarray
    """(d, r) float64, r = rank of the ridge weights (<= d)."""
    alpha: float
    """The ridge penalty cross-validation chose."""
    figures: dict = field(default_factory=dict)
    """train_corr / val_corr: Pearson correlation of embedding and HOG distances over pairs."""

    def embed(self, x: np.ndarray) -> np.ndarray:
        """(n, d) or (d,) -> (n, r) float64."""
        x = np.atleast_2d(np.asarray(x, np.float64))
        if x.shape[1] != len(self.x_mean):
            raise GarmentError(f"the {self.space} style map takes {len(self.x_mean)} values, got {x.shape[1]}")
        return (x - self.x_mean) @ self.proj


def pair_correlation(e: np.ndarray, h: np.ndarray, seed: int = 0) -> float:
    """Pearson correlation of the pairwise distances of embeddings e (n, r) and HOG h (n, 6084)
    over all pairs (a seeded sample of MAX_PAIRS when there are more); NaN with < 3 rows."""
    n = len(e)
    if n < 3:
        return float("nan")
    i, j = np.triu_indices(n, 1)
    if len(i) > MAX_PAIRS:
        pick = np.random.default_rng(seed).choice(len(i), MAX_PAIRS, replace=False)
        i, j = i[pick], j[pick]
    a = np.linalg.norm(np.asarray(e, np.float64)[i] - np.asarray(e, np.float64)[j], axis=1)
    hh = np.asarray(h, np.float64)
    b = np.linalg.norm(hh[i] - hh[j], axis=1)
    if a.std() == 0 or b.std() == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def fit_style_map(space: str, x: np.ndarray, hog: np.ndarray, scale: float, val_x: np.ndarray | None = None,
                  val_hog: np.ndarray | None = None, seed: int = 0) -> StyleMap:
    """Ridge (penalty by 5-fold cross-validation) of x (n, d) onto the clean sketches' HOG (n, 6084);
    ``scale``: the HOG distance that is 1 in the embedding (> 0). Figures on training pairs and,
    with val_x / val_hog, on validation pairs."""
    if space not in SPACES:
        raise GarmentError(f"style map space must be one of {', '.join(SPACES)}, got {space!r}")
    if not (np.isfinite(scale) and scale > 0):
        raise GarmentError(f"style map scale must be a positive number, got {scale!r}")
    r = fit_ridge_cv(x, hog, seed=seed)
    u, s, _ = np.linalg.svd(r.W, full_matrices=False)
    keep = s > 1e-9 * max(float(s[0]) if len(s) else 0.0, 1e-300)
    sm = StyleMap(space, r.x_mean.copy(), u[:, keep] * (s[keep] / float(scale)), r.alpha)
    sm.figures["train_corr"] = pair_correlation(sm.embed(x), hog, seed)
    if val_x is not None and val_hog is not None and len(val_x) >= 3:
        sm.figures["val_corr"] = pair_correlation(sm.embed(val_x), val_hog, seed)
    return sm


def save_style_maps(maps: dict, directory: str | Path) -> None:
    """Write {space: StyleMap} to ``directory / FILE`` (nothing when empty)."""
    if not maps:
        return
    arrays = {}
    for sp, m in maps.items():
        arrays[f"{sp}_x_mean"], arrays[f"{sp}_proj"] = m.x_mean, m.proj
        arrays[f"{sp}_alpha"] = np.array(m.alpha)
        arrays[f"{sp}_figures"] = np.array([m.figures.get("train_corr", np.nan), m.figures.get("val_corr", np.nan)])
    np.savez_compressed(Path(directory) / FILE, **arrays)


def load_style_maps(directory: str | Path) -> dict:
    """{space: StyleMap} from ``directory / FILE``; {} for a model saved without it."""
    f = Path(directory) / FILE
    if not f.exists():
        return {}
    a = np.load(f)
    out = {}
    for sp in SPACES:
        if f"{sp}_proj" in a:
            tr, va = (float(v) for v in a[f"{sp}_figures"])
            figs = {k: v for k, v in (("train_corr", tr), ("val_corr", va)) if np.isfinite(v)}
            out[sp] = StyleMap(sp, a[f"{sp}_x_mean"], a[f"{sp}_proj"], float(a[f"{sp}_alpha"]), figs)
    return out


def fit_model_style_maps(model, p_unit: np.ndarray, hog: np.ndarray, val_p: np.ndarray | None = None,
                         val_hog: np.ndarray | None = None, seed: int = 0) -> dict:
    """Fit both maps of a trained :class:`~garment_ops.learn.model.GarmentModel` from its
    training designs (p_unit (n, p) in [0, 1], their clean sketches' HOG (n, 6084)) and, for the
    figures, validation ones; stores them in ``model.style_maps`` and returns them. The unit is
    the Siamese metric's (``meta["style_hog_scale"]``, or the median training pair distance)."""
    p_unit = np.asarray(p_unit, np.float64)
    scale = model.meta.get("style_hog_scale")
    if not scale:
        i, j = np.triu_indices(len(hog), 1)
        h = np.asarray(hog, np.float64)
        scale = float(np.median(np.linalg.norm(h[i] - h[j], axis=1))) if len(i) else 1.0
    predict = model.predicted_m
    has_val = val_p is not None and val_hog is not None and len(val_p) >= 3
    maps = {"params": fit_style_map("params", p_unit, hog, float(scale), val_p if has_val else None,
                                    val_hog if has_val else None, seed),
            "mesh": fit_style_map("mesh", predict(p_unit), hog, float(scale), predict(val_p) if has_val else None,
                                  val_hog if has_val else None, seed)}
    model.style_maps = maps
    model.meta["style_maps"] = {sp: {"alpha": m.alpha, **m.figures} for sp, m in maps.items()}
    return maps
