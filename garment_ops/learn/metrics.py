"""The paper's Table 1 metrics, as pure functions of arrays.

Every error is an average L2 error in % of a [0, 1]-normalised range:

- vectors in [0, 1] (garment parameters, material in log space, body betas) give the root-mean-square error per
  component: ``100 * mean_i |x_hat_i - x_i|_2 / sqrt(d)``;
- vertices give the mean Euclidean distance per vertex divided by one scale per type
  (the largest side of the bounding box of that type's training drapes, or of the mean
  body for body vertices): ``100 * mean_{i,v} |v_hat - v|_2 / scale``.

Mesh PCA coefficients are compared in one scale per type, like vertices: the L2 error
of the coefficient vector divided by the L2 norm of the vector of coefficient ranges
over the training drapes (the diagonal of their bounding box in PCA space). A
per-coefficient [0, 1] range would blow the last, tiny components' noise up to tens
of per cent.
"""

from __future__ import annotations

import numpy as np

KEYS = ("mesh_pca_pct", "mesh_vert_pct", "body_betas_pct", "body_vert_pct", "garment_params_pct", "material_pct",
        "mesh_vert_mm")


def unit_rms_pct(pred: np.ndarray, true: np.ndarray) -> float:
    """(n, d) values in [0, 1] -> mean over samples of the RMS error per component, in %."""
    p, t = np.atleast_2d(pred).astype(np.float64), np.atleast_2d(true).astype(np.float64)
    if p.size == 0:
        return float("nan")
    return float(100.0 * np.mean(np.linalg.norm(p - t, axis=1) / np.sqrt(p.shape[1])))


def pca_pct(pred: np.ndarray, true: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """(n, k) PCA coefficients (metres) -> mean L2 error in % of the diagonal of the
    training coefficients' bounding box (``|hi - lo|_2``)."""
    diag = float(np.linalg.norm(np.asarray(hi, np.float64) - np.asarray(lo, np.float64)))
    p, t = np.atleast_2d(pred).astype(np.float64), np.atleast_2d(true).astype(np.float64)
    if p.size == 0 or diag <= 0:
        return float("nan")
    return float(100.0 * np.mean(np.linalg.norm(p - t, axis=1)) / diag)


def vertex_error(pred: np.ndarray, true: np.ndarray) -> np.ndarray:
    """(n, V, 3), (n, V, 3) -> (n,) mean Euclidean distance per vertex (input units)."""
    return np.linalg.norm(np.asarray(pred, np.float64) - np.asarray(true, np.float64), axis=-1).mean(-1)


def vert_pct(pred: np.ndarray, true: np.ndarray, scale: float) -> float:
    """Mean per-vertex distance in % of ``scale`` (same units)."""
    e = vertex_error(pred, true)
    return float(100.0 * e.mean() / scale) if e.size else float("nan")


def vert_mm(pred: np.ndarray, true: np.ndarray) -> float:
    """Mean per-vertex distance in millimetres of vertices given in metres."""
    e = vertex_error(pred, true)
    return float(1000.0 * e.mean()) if e.size else float("nan")
