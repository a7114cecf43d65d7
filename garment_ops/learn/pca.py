"""The PCA of one garment type's draped meshes: M's compressed coordinates.

Fitted on the training drapes only, kept inside :class:`~garment_ops.learn.model.GarmentModel`
(saved and loaded with it). Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from garment_ops.errors import GarmentError


@dataclass
class MeshPCA:
    """PCA of draped meshes of one type: ``coeffs = (verts.flat - mean) @ components.T``.

    Fitted on the training part only. ``scale`` (metres) is the one vertex scale of the
    type (the largest side of the training drapes' bounding box), used by the Table 1
    metrics; ``coef_lo``/``coef_hi`` are each coefficient's range over the training part.
    """

    mean: np.ndarray
    """(3V,) float64 metres."""
    components: np.ndarray
    """(k, 3V) float64, orthonormal rows."""
    variance: np.ndarray
    """(k,) variance of each coefficient over the training part (m^2)."""
    explained: float
    """Share of the training drapes' variance the k components keep."""
    scale: float
    coef_lo: np.ndarray
    coef_hi: np.ndarray

    @property
    def k(self) -> int:
        return int(self.components.shape[0])

    def encode(self, verts: np.ndarray) -> np.ndarray:
        """(n, V, 3) metres -> (n, k)."""
        x = np.asarray(verts, np.float64).reshape(len(verts), -1)
        return (x - self.mean) @ self.components.T

    def decode(self, coeffs: np.ndarray) -> np.ndarray:
        """(n, k) -> (n, V, 3) float32 metres."""
        c = np.atleast_2d(np.asarray(coeffs, np.float64))
        return (self.mean + c @ self.components).reshape(len(c), -1, 3).astype(np.float32)


def fit_pca(verts: np.ndarray, k: int = 200) -> MeshPCA:
    """PCA of (n, V, 3) training drapes; ``k`` is capped at n - 1 (the rank of centred data)."""
    x = np.asarray(verts, np.float64).reshape(len(verts), -1)
    if len(x) < 2:
        raise GarmentError(f"a mesh PCA needs at least 2 training drapes, got {len(x)}")
    if not np.isfinite(x).all():
        raise GarmentError("training drapes contain NaN vertices (only ok samples can be learnt from)")
    mean = x.mean(0)
    xc = x - mean
    _, s, vt = np.linalg.svd(xc, full_matrices=False)
    k = int(min(k, len(x) - 1, vt.shape[0]))
    var = s**2 / (len(x) - 1)
    total = float(var.sum())
    comps = vt[:k]
    coef = xc @ comps.T
    lo3 = x.reshape(len(x), -1, 3).min((0, 1))
    hi3 = x.reshape(len(x), -1, 3).max((0, 1))
    return MeshPCA(mean, comps, var[:k], float(var[:k].sum() / total) if total > 0 else 1.0,
                   float((hi3 - lo3).max()), coef.min(0), coef.max(0))
