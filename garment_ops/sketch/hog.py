"""HOG descriptors of sketches, and the distance between sketches built on them."""

from __future__ import annotations

import numpy as np

from garment_ops.errors import GarmentError

__all__ = ["hog_descriptor", "hog_distance"]


def hog_descriptor(
    img: np.ndarray, orientations: int = 9, cell_px: int = 16, block_cells: int = 2
) -> np.ndarray:
    """Histogram of oriented gradients of a (h, w) sketch (scikit-image).

    img: (h, w) float in [0, 1] or uint8. Defaults: 9 orientations, 16-px
    cells, 2x2-cell blocks, L2-Hys block norm; a 224x224 image gives a
    (6084,) float32 vector (13 x 13 blocks x 4 cells x 9 orientations).
    """
    from skimage.feature import hog

    a = np.asarray(img)
    if a.ndim != 2:
        raise GarmentError(f"HOG needs a 2-D greyscale sketch, got shape {a.shape}")
    if a.dtype == np.uint8:
        a = a.astype(np.float32) / 255.0
    if min(a.shape) < cell_px * block_cells:
        raise GarmentError(f"sketch of {a.shape[1]}x{a.shape[0]} px is too small for HOG ({cell_px * block_cells} px minimum)")
    d = hog(
        a.astype(np.float64),
        orientations=orientations,
        pixels_per_cell=(cell_px, cell_px),
        cells_per_block=(block_cells, block_cells),
        block_norm="L2-Hys",
        feature_vector=True,
    )
    return d.astype(np.float32)


def hog_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Euclidean distance between two HOG descriptors (or two sketches of one size)."""
    a = np.asarray(a)
    b = np.asarray(b)
    if a.ndim == 2:
        a = hog_descriptor(a)
    if b.ndim == 2:
        b = hog_descriptor(b)
    if a.shape != b.shape:
        raise GarmentError(f"descriptors differ in length: {a.shape} vs {b.shape}")
    return float(np.linalg.norm(a.astype(np.float64) - b.astype(np.float64)))
