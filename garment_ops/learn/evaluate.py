"""Table 1 of the paper for one model on some samples, with the two baselines.

From a **sketch** (S -> L -> P and M) and from **parameters** (P -> L -> P and M), the
errors of :mod:`garment_ops.learn.metrics` for the mesh (PCA coefficients and vertices),
the body (betas and vertices), the garment parameters and (apart) the material. Baselines
on the same samples, each fitted on the model's training part: ``mean`` (the training mean
of P and M, whatever the input), nearest-neighbour retrieval (the training drape whose
clean sketch is closest in HOG), ``ridge_hog`` (closed-form ridge from the same HOG to P
and M, penalty by cross-validation), the direct S -> M network trained beside the model
without the joint terms, and from parameters ``ridge_params`` (ridge from P to M).
Pure: torch + numpy.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from garment_ops.errors import GarmentError

from . import metrics as MX
from .data import Samples
from .features import hog_features
from .model import GarmentModel, direct_s2m
from .train import FitResult, hog_distance_matrix


@dataclass
class Baselines:
    """What the baselines need, saved beside a model (``baselines.npz``, ``baseline_s2m.pt``)."""

    bank_hog: np.ndarray
    """(n, 6084) HOG of the training drapes' clean sketches."""
    bank_p: np.ndarray
    """(n, p) their P in [0, 1]."""
    bank_m: np.ndarray
    """(n, k) their scaled PCA coefficients."""
    direct: Any = None
    """The direct S -> M torch module (eval mode), or None."""
    _ridge: dict | None = None

    def ridge(self, name: str):
        """The closed-form references, fitted on the bank (the training part) on first use:
        ``"hog"``: HOG of the clean sketch -> [P, M]; ``"params"``: P -> M. Each penalty is
        chosen by 5-fold cross-validation on the bank (:func:`~garment_ops.learn.ridge.fit_ridge_cv`)."""
        from .ridge import fit_ridge_cv

        if self._ridge is None:
            self._ridge = {}
        if name not in self._ridge:
            p = self.bank_p.astype(np.float64)
            if name == "hog":
                x = self.bank_hog.astype(np.float64)
                self._ridge[name] = (fit_ridge_cv(x, p), fit_ridge_cv(x, self.bank_m))
            elif name == "params":
                self._ridge[name] = fit_ridge_cv(p, self.bank_m)
            else:
                raise GarmentError(f"unknown ridge reference {name!r}")
        return self._ridge[name]


def save_baselines(directory: str | Path, result: FitResult) -> None:
    import torch

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    if result.bank is not None:
        np.savez_compressed(d / "baselines.npz", hog=result.bank["hog"], p_unit=result.bank["p_unit"], m=result.bank["m"])
    if result.baseline is not None:
        torch.save(result.baseline.state_dict(), d / "baseline_s2m.pt")


def load_baselines(directory: str | Path, model: GarmentModel) -> Baselines | None:
    """The baselines saved beside a model, or None when it has none."""
    import torch

    d = Path(directory)
    if not (d / "baselines.npz").exists():
        return None
    a = np.load(d / "baselines.npz")
    direct = None
    if (d / "baseline_s2m.pt").exists():
        direct = direct_s2m(model.config, model.pca.k, model.sketch_px)
        direct.load_state_dict(torch.load(d / "baseline_s2m.pt", map_location="cpu", weights_only=True))
        direct.eval()
    return Baselines(a["hog"].astype(np.float32), a["p_unit"], a["m"], direct)


@functools.lru_cache(maxsize=1)
def _body_basis():
    from garment_ops.body.basis import load_basis

    b = load_basis()
    flat = b.dir_verts.reshape(b.dir_verts.shape[0], -1).astype(np.float64)
    mean = b.mean_verts.reshape(-1).astype(np.float64)
    m3 = mean.reshape(-1, 3)
    return mean, flat, float((m3.max(0) - m3.min(0)).max())


def body_verts(betas: np.ndarray) -> np.ndarray:
    """(n, 10) -> (n, N, 3) body vertices (metres, before the floor shift: exactly linear in B)."""
    mean, flat, _ = _body_basis()
    b = np.atleast_2d(np.asarray(betas, np.float64))
    return (mean + b @ flat).reshape(len(b), -1, 3)


def body_scale() -> float:
    """The body-vertex scale: the largest side of the mean body's bounding box (metres)."""
    return _body_basis()[2]


def table_row(model: GarmentModel, p_hat: np.ndarray | None, m_hat: np.ndarray, s: Samples) -> dict:
    """The Table 1 cells of predictions ``p_hat`` ((n, p) in [0, 1], or None: mesh only)
    and ``m_hat`` ((n, k) scaled PCA coefficients) against the truth of ``s``."""
    verts_hat = model.m_to_verts(m_hat)
    c_true = model.pca.encode(s.verts)
    row = {"mesh_pca_pct": MX.pca_pct(np.asarray(m_hat, np.float64) * model.m_scale, c_true, model.pca.coef_lo, model.pca.coef_hi),
           "mesh_vert_pct": MX.vert_pct(verts_hat, s.verts, model.pca.scale),
           "mesh_vert_mm": MX.vert_mm(verts_hat, s.verts)}
    if p_hat is not None:
        p_true = model.space.normalise(s.params, s.material, s.betas)
        sl = model.space.slices()
        b_hat = model.space.denormalise(p_hat)[2]
        row.update({
            "body_betas_pct": MX.unit_rms_pct(np.clip(p_hat[:, sl["betas"]], 0, 1), p_true[:, sl["betas"]]),
            "body_vert_pct": MX.vert_pct(body_verts(b_hat), body_verts(s.betas), body_scale()),
            "garment_params_pct": MX.unit_rms_pct(np.clip(p_hat[:, sl["garment"]], 0, 1), p_true[:, sl["garment"]]),
            "material_pct": MX.unit_rms_pct(np.clip(p_hat[:, sl["material"]], 0, 1), p_true[:, sl["material"]]),
        })
    return {k: row[k] for k in MX.KEYS if k in row}


def _net(model: GarmentModel, fn, *arrays):
    import torch

    model.net.eval()
    with torch.no_grad():
        out = fn(*[torch.as_tensor(np.asarray(a, np.float32)) for a in arrays])
    return tuple(o.numpy() for o in out) if isinstance(out, tuple) else out.numpy()


def predict_from_sketch_inputs(model: GarmentModel, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Encoder inputs (n, ...) -> (P in [0, 1] (n, p), M (n, k))."""
    return _net(model, lambda t: (lambda z: (model.net.l2p(z), model.net.l2m(z)))(model.net.sketch_latent(t)), x)


def predict_from_params(model: GarmentModel, s: Samples) -> tuple[np.ndarray, np.ndarray]:
    p = model.space.normalise(s.params, s.material, s.betas)
    return _net(model, lambda t: (lambda z: (model.net.l2p(z), model.net.l2m(z)))(model.net.p2l(t)), p)


def contact_row(model: GarmentModel, verts: np.ndarray, betas: np.ndarray) -> dict:
    """Penetration of predicted drapes ``verts`` (n, V, 3) on bodies ``betas`` (n, 10),
    before and after :meth:`GarmentModel.resolve_contact`: the mean and worst share of
    vertices more than 2 mm inside the full-resolution body (in %, as the simulator's
    quality check scores a drape), the share of vertices moved and the deepest
    penetration before and after (mm, against the collision surface)."""
    from .contact import inside_shares

    after, reports = model.resolve_contact(verts, betas)
    sh = inside_shares({"before": verts, "after": after}, betas)
    return {"inside_before_pct": 100.0 * float(sh["before"].mean()), "inside_after_pct": 100.0 * float(sh["after"].mean()),
            "worst_before_pct": 100.0 * float(sh["before"].max()), "worst_after_pct": 100.0 * float(sh["after"].max()),
            "moved_pct": 100.0 * float(np.mean([r.moved / r.vertices for r in reports])),
            "max_depth_before_mm": max(r.max_depth_before_mm for r in reports),
            "max_depth_after_mm": max(r.max_depth_after_mm for r in reports)}


def evaluate(model: GarmentModel, s: Samples, baselines: Baselines | None = None, contact: bool = True) -> dict:
    """Table 1 of ``model`` on samples ``s`` (with sketches): from the clean sketch, from
    the augmented sketches (every view after the first, averaged), from parameters, and
    the baselines from the clean sketch; with ``contact``, the penetration of the predicted
    drapes before and after resolving them against their bodies (:func:`contact_row`;
    from parameters on the true body, from the clean sketch on the predicted body, as the
    service shows them). Keys as ``garment evaluate --json`` prints."""
    if len(s) == 0:
        raise GarmentError(f"no {model.garment_type} samples to evaluate")
    if s.sketches is None:
        raise GarmentError("evaluation needs the samples' sketches")
    if s.verts.shape[1] != model.pca.mean.size // 3:
        raise GarmentError(f"the samples have {s.verts.shape[1]} vertices, the {model.garment_type} model "
                           f"{model.pca.mean.size // 3}: evaluate on a store of the same resolution")
    if s.sketches.shape[-1] != model.sketch_px:
        raise GarmentError(f"the store's sketches are {s.sketches.shape[-1]} px, the model takes {model.sketch_px}")
    model.check_sketches(s.sketch_identity, f"the store's {model.garment_type} sketches")
    clean = s.sketches[:, 0]
    x_clean = model.sketch_inputs(clean)
    out: dict = {"n": int(len(s))}
    p_sketch, m_sketch = predict_from_sketch_inputs(model, x_clean)
    out["sketch"] = table_row(model, p_sketch, m_sketch, s)
    if s.sketches.shape[1] > 1:
        rows = []
        for v in range(1, s.sketches.shape[1]):
            rows.append(table_row(model, *predict_from_sketch_inputs(model, model.sketch_inputs(s.sketches[:, v])), s))
        out["sketch_augmented"] = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
    p_params, m_params = predict_from_params(model, s)
    out["params"] = table_row(model, p_params, m_params, s)
    if contact:
        out["contact"] = {"params": contact_row(model, model.m_to_verts(m_params), s.betas),
                          "sketch": contact_row(model, model.m_to_verts(m_sketch), model.space.denormalise(p_sketch)[2])}
    out["pca_reconstruction_mm"] = MX.vert_mm(model.pca.decode(model.pca.encode(s.verts)), s.verts)
    if baselines is not None:
        hog = x_clean if model.config.feature == "hog" else hog_features(clean)
        nn = hog_distance_matrix(hog, baselines.bank_hog).argmin(1)
        n = len(s)
        out["baselines"] = {
            "mean": {"sketch": table_row(model, np.repeat(baselines.bank_p.mean(0, keepdims=True), n, 0),
                                         np.repeat(baselines.bank_m.mean(0, keepdims=True), n, 0), s)},
            "nearest_neighbour": {"sketch": table_row(model, baselines.bank_p[nn], baselines.bank_m[nn], s)},
        }
        r_p, r_m = baselines.ridge("hog")
        out["baselines"]["ridge_hog"] = {"sketch": table_row(model, r_p.predict(hog), r_m.predict(hog), s)}
        p_true = model.space.normalise(s.params, s.material, s.betas)
        out["baselines"]["ridge_params"] = {"params": table_row(model, None, baselines.ridge("params").predict(p_true), s)}
        if baselines.direct is not None:
            import torch

            with torch.no_grad():
                m_direct = baselines.direct(torch.as_tensor(x_clean)).numpy()
            out["baselines"]["direct_s2m"] = {"sketch": table_row(model, None, m_direct, s)}
    return out


def format_table(results: dict, split: str = "test") -> str:
    """The evaluation as a text table (one block per type)."""
    cols = ("mesh_pca_pct", "mesh_vert_pct", "mesh_vert_mm", "body_betas_pct", "body_vert_pct", "garment_params_pct",
            "material_pct")
    names = ("mesh PCA %", "mesh vert %", "mesh mm", "betas %", "body vert %", "garment %", "material %")
    head = f"{'':28}" + "".join(f"{c:>12}" for c in names)
    lines = [f"Table 1 ({split} split): L2 errors in % of the [0, 1]-normalised range; vertices: mean distance / type scale",
             head]
    for t, r in results.items():
        if not isinstance(r, dict) or "sketch" not in r:
            continue
        lines.append(f"{t} (n={r['n']})")
        rows = [("from sketch", r["sketch"]), ("from augmented sketch", r.get("sketch_augmented")),
                ("from parameters", r["params"])]
        for name, b in r.get("baselines", {}).items():
            for src, row in b.items():
                rows.append((f"{name.replace('_', ' ')} ({'sketch' if src == 'sketch' else 'parameters'})", row))
        for name, row in rows:
            if row:
                lines.append(f"  {name:26}" + "".join(f"{row[c]:>12.2f}" if c in row else f"{'-':>12}" for c in cols))
        for src, c in r.get("contact", {}).items():
            lines.append(f"  penetration from {'sketch' if src == 'sketch' else 'parameters'}: {c['inside_before_pct']:.2f} % "
                         f"of vertices > 2 mm inside the body (worst {c['worst_before_pct']:.1f} %) -> "
                         f"{c['inside_after_pct']:.2f} % (worst {c['worst_after_pct']:.1f} %) resolved, "
                         f"{c['moved_pct']:.1f} % of vertices moved")
    return "\n".join(lines)


def dumps(results: dict) -> str:
    return json.dumps(results, indent=2, default=float)
