"""HOG descriptors of sketches, and the distance between sketches built on them.

:func:`hog_descriptors` is a vectorised numpy HOG equal (to ~1e-7) to
``skimage.feature.hog(x, orientations, (c, c), (b, b), block_norm="L2-Hys")`` of
the float64 sketch x, as scikit-image 0.26 computes it (its ``_hog.py`` and the
Cython ``_hoghistogram.pyx``); :func:`hog_descriptor_skimage` keeps that
reference for the equality test (tests/test_hog.py). Step by step:

1. gradients: central differences ``g[i] = x[i+1] - x[i-1]`` along rows and
   columns, 0 on the first and last row (column) of the image;
2. per pixel, magnitude ``hypot(g_col, g_row)`` and orientation
   ``rad2deg(arctan2(g_row, g_col)) % 180`` (degrees, unsigned);
3. each whole c x c cell (the ``h % c`` bottom rows and ``w % c`` right columns
   vote nowhere) sums its magnitudes, with no interpolation between bins or
   cells, into bin i when ``i * 180 / n <= orientation < (i + 1) * 180 / n``
   (an orientation that rounds to 180 votes nowhere), then divides by c * c;
   scikit-image sums in float32, here in float64, rounded to float32 at the end;
4. each block of b x b cells (stride one cell) is L2-Hys normalised:
   ``v / sqrt(|v|^2 + 1e-10)``, clipped at 0.2, normalised again (the 1e-10
   matters: a faint block's |v| is of that order once divided by c * c);
5. layout (blocks_row, blocks_col, b, b, orientations), flattened.

No transform_sqrt, no colour channels, no other block norms: the project uses none.
"""

from __future__ import annotations

import numpy as np

from garment_ops.errors import GarmentError

__all__ = ["hog_descriptor", "hog_descriptor_skimage", "hog_descriptors", "hog_distance"]

_EPS = 1e-5
"""scikit-image's block-normalisation epsilon (added squared to the squared norm)."""

_CLIP = 0.2
"""L2-Hys clipping level."""

_CHUNK = 32
"""Images per vectorised pass (bounds the temporaries to a few MB at 224 px)."""


def _as_float64(a: np.ndarray) -> np.ndarray:
    """uint8 -> /255 in float32, then float64; other dtypes -> float64 (the preprocessing
    :func:`hog_descriptor` has always done before calling scikit-image)."""
    if a.dtype == np.uint8:
        a = a.astype(np.float32) / 255.0
    return a.astype(np.float64)


def _check(shape: tuple, orientations: int, cell_px: int, block_cells: int) -> None:
    """Raise GarmentError unless (h, w) = shape[-2:] holds at least one block."""
    for name, v in (("orientations", orientations), ("cell_px", cell_px), ("block_cells", block_cells)):
        if int(v) != v or v < 1:
            raise GarmentError(f"HOG {name} must be a positive integer, got {v!r}")
    if min(shape[-2:]) < cell_px * block_cells:
        raise GarmentError(f"sketch of {shape[-1]}x{shape[-2]} px is too small for HOG "
                           f"({cell_px * block_cells} px minimum)")


def _orientation_edges(orientations: int) -> np.ndarray:
    """(orientations + 1,) float64 bin edges in degrees, ``(180 / n) * i`` as
    scikit-image's Cython loop computes them."""
    return (180.0 / orientations) * np.arange(orientations + 1, dtype=np.float64)


def _central_difference(flat: np.ndarray, p: np.ndarray, step: int, inner: np.ndarray) -> np.ndarray:
    """(k,) float64 ``x[p + step] - x[p - step]`` of the flattened sketch ``flat`` at
    flat indices ``p``, with x = :func:`_as_float64` of it; 0 where not ``inner``
    (on the image's first and last row or column, as scikit-image does)."""
    ahead = _as_float64(flat[np.where(inner, p + step, p)])
    behind = _as_float64(flat[np.where(inner, p - step, p)])
    return np.where(inner, ahead - behind, 0.0)


def _cell_histograms(a: np.ndarray, orientations: int, cell_px: int) -> np.ndarray:
    """(n, h, w) sketches (uint8 or finite float) -> (n, h // c, w // c, orientations)
    float64 cell histograms: the sum of gradient magnitude (intensity units) per bin,
    over c * c, with the gradients of :func:`_as_float64` of the sketch.

    A sketch is mostly paper, and a pixel with no gradient adds 0 to its bin: only
    the pixels whose two row or two column neighbours differ (~10 %) are converted
    to float64 and binned. The conversion is one-to-one, so "differ" can be tested
    on the input itself."""
    n, h, w = a.shape
    c = cell_px
    nr, nc = h // c, w // c
    voting = np.zeros(a.shape, dtype=bool)
    voting[:, 1:-1, :] = a[:, 2:, :] != a[:, :-2, :]
    voting[:, :, 1:-1] |= a[:, :, 2:] != a[:, :, :-2]
    voting[:, nr * c :, :] = False  # gradients on the whole image, votes from whole cells only
    voting[:, :, nc * c :] = False
    p = np.flatnonzero(voting)
    img, q = np.divmod(p, h * w)
    r, col = np.divmod(q, w)
    flat = a.reshape(-1)
    g_row = _central_difference(flat, p, w, (r > 0) & (r < h - 1))
    g_col = _central_difference(flat, p, 1, (col > 0) & (col < w - 1))
    mag = np.hypot(g_col, g_row)
    ang = np.rad2deg(np.arctan2(g_row, g_col)) % 180  # the same expressions as scikit-image's
    # bin i holds e[i] <= ang < e[i+1]; bin `orientations` (at or past 180) is dropped
    nb = orientations + 1
    b = np.searchsorted(_orientation_edges(orientations), ang, side="right") - 1
    idx = ((img * nr + r // c) * nc + col // c) * nb + b
    hist = np.bincount(idx, weights=mag, minlength=n * nr * nc * nb)
    hist = hist.reshape(n, nr, nc, nb)[..., :orientations]
    # scikit-image's cell sum is a float32, divided by the cell's area in float32
    return (hist.astype(np.float32) / np.float32(c * c)).astype(np.float64)


def _l2hys_blocks(hist: np.ndarray, block_cells: int) -> np.ndarray:
    """(n, nr, nc, o) cell histograms -> (n, nr-b+1, nc-b+1, b, b, o) L2-Hys blocks."""
    b = block_cells
    win = np.lib.stride_tricks.sliding_window_view(hist, (b, b), axis=(1, 2))  # (n, R, C, o, b, b)
    v = np.ascontiguousarray(np.moveaxis(win, 3, 5))  # (n, R, C, b, b, o)
    ax = (3, 4, 5)
    v = v / np.sqrt(np.sum(v**2, axis=ax, keepdims=True) + _EPS**2)
    v = np.minimum(v, _CLIP)
    return v / np.sqrt(np.sum(v**2, axis=ax, keepdims=True) + _EPS**2)


def hog_descriptors(
    imgs: np.ndarray, orientations: int = 9, cell_px: int = 16, block_cells: int = 2
) -> np.ndarray:
    """HOG of a stack of sketches, vectorised (equal to scikit-image's, see the module).

    imgs: (n, h, w) float in [0, 1] (white = 1) or uint8. Returns (n, d) float32,
    d = (h//c - b + 1) * (w//c - b + 1) * b * b * orientations for c = cell_px,
    b = block_cells: 6084 for 224 x 224 with the defaults (13 x 13 blocks x 4
    cells x 9 orientations), in scikit-image's order.
    """
    a = np.asarray(imgs)
    if a.ndim != 3:
        raise GarmentError(f"HOG needs a stack of 2-D greyscale sketches (n, h, w), got shape {a.shape}")
    _check(a.shape, orientations, cell_px, block_cells)
    n, h, w = a.shape
    d = (h // cell_px - block_cells + 1) * (w // cell_px - block_cells + 1) * block_cells**2 * orientations
    out = np.empty((n, d), dtype=np.float32)
    if a.dtype != np.uint8 and not np.isfinite(a).all():
        raise GarmentError("the sketch contains NaN or infinite pixels")
    for s in range(0, n, _CHUNK):
        x = a[s : s + _CHUNK]
        hist = _cell_histograms(x, orientations, cell_px)
        out[s : s + len(x)] = _l2hys_blocks(hist, block_cells).reshape(len(x), d)
    return out


def hog_descriptor(
    img: np.ndarray, orientations: int = 9, cell_px: int = 16, block_cells: int = 2
) -> np.ndarray:
    """Histogram of oriented gradients of one (h, w) sketch.

    img: (h, w) float in [0, 1] or uint8. Defaults: 9 orientations, 16-px
    cells, 2x2-cell blocks, L2-Hys block norm; a 224x224 image gives a
    (6084,) float32 vector (13 x 13 blocks x 4 cells x 9 orientations).
    """
    a = np.asarray(img)
    if a.ndim != 2:
        raise GarmentError(f"HOG needs a 2-D greyscale sketch, got shape {a.shape}")
    return hog_descriptors(a[None], orientations, cell_px, block_cells)[0]


def hog_descriptor_skimage(
    img: np.ndarray, orientations: int = 9, cell_px: int = 16, block_cells: int = 2
) -> np.ndarray:
    """:func:`hog_descriptor` computed by ``skimage.feature.hog`` (the reference; ~10x slower)."""
    from skimage.feature import hog

    a = np.asarray(img)
    if a.ndim != 2:
        raise GarmentError(f"HOG needs a 2-D greyscale sketch, got shape {a.shape}")
    _check(a.shape, orientations, cell_px, block_cells)
    d = hog(
        _as_float64(a),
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
