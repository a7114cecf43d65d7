"""Closed-form ridge regression with its regularisation chosen by cross-validation.

The reference every learned mapping is measured against: ``ridge_hog`` (HOG of the
clean sketch -> P and M) and ``ridge_params`` (P -> M) in ``garment evaluate``. Inputs
are centred (not scaled: HOG cells share one unit, P is already in [0, 1]); the solve is
in the dual (an n x n system) when there are more features than samples. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from garment_ops.errors import GarmentError

__all__ = ["ALPHAS", "Ridge", "fit_ridge", "fit_ridge_cv"]

ALPHAS = tuple(float(a) for a in np.logspace(-3, 4, 15))
"""The grid cross-validation picks from, as a multiple of the mean squared feature norm / n
(so one grid suits HOG vectors and [0, 1] parameters alike)."""


@dataclass(frozen=True)
class Ridge:
    """y = (x - x_mean) @ W + y_mean."""

    x_mean: np.ndarray
    """(d,)"""
    y_mean: np.ndarray
    """(o,)"""
    W: np.ndarray
    """(d, o)"""
    alpha: float
    """The penalty used (absolute, on |W|^2)."""

    def predict(self, x: np.ndarray) -> np.ndarray:
        """(n, d) -> (n, o) float64."""
        return (np.asarray(x, np.float64) - self.x_mean) @ self.W + self.y_mean


def fit_ridge(x: np.ndarray, y: np.ndarray, alpha: float) -> Ridge:
    """Ridge of (n, d) ``x`` onto (n, o) ``y`` with penalty ``alpha`` (>= 0)."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.ndim != 2 or y.ndim != 2 or len(x) != len(y) or len(x) < 2:
        raise GarmentError(f"ridge needs (n, d) and (n, o) arrays with n >= 2, got {x.shape} and {y.shape}")
    xm, ym = x.mean(0), y.mean(0)
    xc, yc = x - xm, y - ym
    n, d = xc.shape
    if d > n:
        w = xc.T @ np.linalg.solve(xc @ xc.T + alpha * np.eye(n), yc)
    else:
        w = np.linalg.solve(xc.T @ xc + alpha * np.eye(d), xc.T @ yc)
    return Ridge(xm, ym, w, float(alpha))


def fit_ridge_cv(x: np.ndarray, y: np.ndarray, folds: int = 5, seed: int = 0,
                 alphas: tuple[float, ...] = ALPHAS) -> Ridge:
    """Ridge with the penalty that gives the least squared error over ``folds``-fold
    cross-validation on (x, y) (a seeded split), refitted on all of it."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    n = len(x)
    k = max(2, min(int(folds), n))
    scale = float(np.mean(np.sum((x - x.mean(0)) ** 2, axis=1)))
    grid = [a * max(scale, 1e-12) for a in alphas]
    parts = np.array_split(np.random.default_rng([int(seed), 0x41D6E]).permutation(n), k)
    errors = np.zeros(len(grid))
    for f in parts:
        if len(f) == 0 or len(f) == n:
            continue
        rest = np.setdiff1d(np.arange(n), f)
        xr, yr = x[rest], y[rest]
        xm, ym = xr.mean(0), yr.mean(0)
        xc, yc, xf = xr - xm, yr - ym, x[f] - xm
        # one eigendecomposition of the Gram matrix serves every penalty
        g = xc @ xc.T
        lam, q = np.linalg.eigh(g)
        qy = q.T @ yc
        kf = xf @ xc.T @ q
        for j, a in enumerate(grid):
            pred = kf @ (qy / (lam + a)[:, None]) + ym
            errors[j] += float(np.sum((pred - y[f]) ** 2))
    return fit_ridge(x, y, grid[int(np.argmin(errors))])
