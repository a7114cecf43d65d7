"""Normalising a hand-drawn sketch to the look of a rendered one.

Any size, PNG or JPEG, coloured or transparent background, thick or thin
strokes: the strokes are separated from the background, thinned to their centre
lines, and redrawn with the framing (:mod:`~garment_ops.sketch.strokes`), line
width and contrast of a rendered sketch. With the body framing the image is read
at the canvas's scale: the whole image is the body window (a non-square image is
centred on it with its longer side across the window), so where and how large a
garment is drawn is kept; ``fit=True`` frames a scale-free drawing by the fit rule
instead. An image that is empty, that
looks like a photo rather than a line drawing, or a file that is not an image
raises :class:`~garment_ops.sketch.io.SketchImageError`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .config import SketchConfig
from .contours import chain
from .io import SketchImageError, open_image
from .strokes import Stroke, draw_strokes, fit_strokes, stroke_length

__all__ = ["canvas_strokes", "ink_map", "normalize_user_sketch", "skeleton_strokes"]

MAX_SIDE = 1024
"""Larger inputs are reduced (keeping every stroke pixel) before thinning."""
MIN_CONTRAST = 0.2
"""Strokes must differ from the background by at least this (0..1 colour distance)."""
MAX_INK_FRACTION = 0.25
"""More ink than this fraction of the image is not a line drawing."""
MAX_WIDTH_FRACTION = 0.12
"""Strokes wider than this fraction of the drawing's diagonal make a filled shape."""
MAX_INPUT_SIDE = 2048
"""Larger inputs are box-reduced to at most this side before anything else."""


def _to_rgb_alpha(image, max_side: int = MAX_INPUT_SIDE) -> tuple[np.ndarray, np.ndarray | None]:
    """(h, w, 3) float in [0, 1] and an optional (h, w) alpha in [0, 1]."""
    from PIL import Image

    if isinstance(image, (str, Path)):
        image = open_image(image)
    if isinstance(image, Image.Image):
        has_alpha = image.mode in ("RGBA", "LA", "PA") or (image.mode == "P" and "transparency" in image.info)
        im = image.convert("RGBA" if has_alpha else "RGB")
        factor = int(np.ceil(max(im.size) / max_side))
        if factor > 1:  # a box filter keeps thin strokes as fainter lines
            im = im.reduce(factor)
        a = np.asarray(im, dtype=np.float32) / 255.0
    else:
        a = np.asarray(image)
        if a.dtype == np.uint8:
            a = a.astype(np.float32) / 255.0
        a = a.astype(np.float32)
        if a.ndim == 2:
            a = np.repeat(a[..., None], 3, axis=2)
        if a.ndim != 3 or a.shape[2] not in (3, 4):
            raise SketchImageError(f"an image array must be (h, w), (h, w, 3) or (h, w, 4), got {a.shape}")
        factor = int(np.ceil(max(a.shape[:2]) / max_side))
        if factor > 1:
            h2, w2 = a.shape[0] // factor * factor, a.shape[1] // factor * factor
            a = a[:h2, :w2].reshape(h2 // factor, factor, w2 // factor, factor, -1).mean(axis=(1, 3))
        has_alpha = a.shape[2] == 4
    if a.shape[0] < 8 or a.shape[1] < 8:
        raise SketchImageError(f"the image is too small ({a.shape[1]}x{a.shape[0]} px)")
    if not np.all(np.isfinite(a)):
        raise SketchImageError("the image contains NaN or infinite values")
    if has_alpha:
        return a[..., :3], a[..., 3]
    return a[..., :3], None


def ink_map(image, max_side: int = MAX_INPUT_SIDE) -> np.ndarray:
    """Stroke strength (h, w) float32 in [0, 1]: 0 background, 1 strongest ink.

    The background is a smooth (quadratic) colour field fitted robustly to the
    pixels that look like paper, so uneven lighting of a photographed page is
    not taken for ink; strength is the largest per-channel difference from
    it. A transparent background counts as
    background whatever its stored colour; where alpha carries the drawing
    (opaque strokes on a transparent canvas), alpha is the strength.
    """
    rgb, alpha = _to_rgb_alpha(image, max_side)
    if alpha is not None:
        transparent = alpha < 0.5
        if transparent.mean() > 0.5:
            # Strokes drawn on a transparent canvas: opacity is the ink.
            return alpha.astype(np.float32)
        white = np.ones_like(rgb)
        rgb = rgb * alpha[..., None] + white * (1.0 - alpha[..., None])
    h, w = rgb.shape[:2]
    m = max(1, min(h, w) // 50)
    border = np.concatenate(
        [rgb[:m].reshape(-1, 3), rgb[-m:].reshape(-1, 3), rgb[:, :m].reshape(-1, 3), rgb[:, -m:].reshape(-1, 3)]
    )
    bg = np.median(border, axis=0)
    strength = _channel_max_abs(rgb - bg)
    field = _background_field(rgb, strength)
    if field is not None:
        strength = _channel_max_abs(rgb - field)
    return strength.astype(np.float32)


def _channel_max_abs(d: np.ndarray) -> np.ndarray:
    """max over the last axis of |d| for (h, w, 3): the same as ``np.abs(d).max(axis=2)``,
    several times faster (numpy's reduction over a short last axis is slow)."""
    a = np.abs(d)
    return np.maximum(np.maximum(a[..., 0], a[..., 1]), a[..., 2])


def _background_field(rgb: np.ndarray, strength: np.ndarray) -> np.ndarray | None:
    """A quadratic colour field (h, w, 3) fitted to paper-like pixels, or None."""
    h, w = strength.shape
    step = max(1, int(max(h, w) // 96))
    ys, xs = np.mgrid[0:h:step, 0:w:step]
    sub_rgb = rgb[ys, xs].reshape(-1, 3)
    sub_s = strength[ys, xs].ravel()
    u = (xs.ravel() / max(w - 1, 1)) * 2 - 1
    v = (ys.ravel() / max(h - 1, 1)) * 2 - 1
    basis = np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=1)
    keep = sub_s <= np.percentile(sub_s, 60)  # ink is at most a quarter of the page
    if keep.sum() < 20:
        return None
    for _ in range(2):
        coef, *_ = np.linalg.lstsq(basis[keep], sub_rgb[keep], rcond=None)
        res = np.max(np.abs(sub_rgb - basis @ coef), axis=1)
        mad = np.median(res[keep]) + 1e-3
        keep = res < 4.0 * mad + 0.02
        if keep.sum() < 20:
            return None
    uu = (np.arange(w) / max(w - 1, 1)) * 2 - 1
    vv = (np.arange(h) / max(h - 1, 1)) * 2 - 1
    out = np.empty((h, w, 3), dtype=np.float32)
    for c in range(3):
        k = coef[:, c]
        row = (k[0] + k[1] * uu + k[3] * uu * uu).astype(np.float32)
        out[..., c] = row[None, :] + ((k[2] + k[5] * vv) * vv).astype(np.float32)[:, None]
        out[..., c] += (k[4] * vv).astype(np.float32)[:, None] * uu.astype(np.float32)[None, :]
    return out


def _binarize(strength: np.ndarray) -> np.ndarray:
    from skimage.filters import threshold_otsu

    peak = float(np.percentile(strength, 99.95))
    if peak < MIN_CONTRAST:
        raise SketchImageError("no strokes found: the image is empty or has no contrast between lines and background")
    thr = float(threshold_otsu(strength))
    thr = min(max(thr, 0.5 * MIN_CONTRAST), 0.6 * peak)
    ink = strength > thr
    frac = float(ink.mean())
    if frac > MAX_INK_FRACTION:
        raise SketchImageError(
            f"this looks like a photo or a filled picture, not a line drawing ({100 * frac:.0f} % of the image is ink)"
        )
    return ink


def _check_line_drawing(ink: np.ndarray, skel: np.ndarray) -> None:
    from scipy.ndimage import label

    lab, n = label(ink, structure=np.ones((3, 3)))
    if n == 0 or skel.sum() == 0:
        raise SketchImageError("no strokes found: the image is empty")
    sizes = np.bincount(lab.ravel())[1:]
    specks = int(np.sum(sizes <= 4))
    if n > 300 and specks > 0.5 * n:
        raise SketchImageError(
            f"this looks like a photo or noise, not a line drawing ({n} separate specks of ink)"
        )
    # Stroke width along the centre lines, relative to the drawing's size:
    # a few per cent for line drawings, tens of per cent for filled shapes.
    from scipy.ndimage import distance_transform_edt

    rr, cc = np.nonzero(ink)
    extent = float(np.hypot(np.ptp(rr) + 1, np.ptp(cc) + 1))
    # the distance transform of the ink's bounding box (one background pixel round it) is
    # the whole image's there: everything outside is background
    r0, r1, c0, c1 = rr.min(), rr.max() + 1, cc.min(), cc.max() + 1
    box = np.zeros((r1 - r0 + 2, c1 - c0 + 2), dtype=bool)
    box[1:-1, 1:-1] = ink[r0:r1, c0:c1]
    width = 2.0 * float(np.median(distance_transform_edt(box)[1:-1, 1:-1][skel[r0:r1, c0:c1]]))
    if width > MAX_WIDTH_FRACTION * extent:
        raise SketchImageError(
            "this looks like a filled shape or a photo, not a line drawing "
            f"(strokes {width:.0f} px wide on a drawing {extent:.0f} px across)"
        )


def _reduce_keep_ink(ink: np.ndarray) -> tuple[np.ndarray, int]:
    f = int(np.ceil(max(ink.shape) / MAX_SIDE))
    if f <= 1:
        return ink, 1
    h, w = ink.shape
    hp, wp = -(-h // f) * f, -(-w // f) * f
    pad = np.zeros((hp, wp), dtype=bool)
    pad[:h, :w] = ink
    return pad.reshape(hp // f, f, wp // f, f).any(axis=(1, 3)), f


def skeleton_strokes(ink: np.ndarray, min_speck_px: int = 3) -> list[Stroke]:
    """Centre-line polylines of a binary ink mask (h, w), in pixel coordinates.

    Specks of ink with at most ``min_speck_px`` pixels are ignored (scanner or
    JPEG noise). Points are (col, row) of pixel centres, row 0 at the top.
    """
    from scipy.ndimage import gaussian_filter1d, label
    from skimage.morphology import skeletonize

    lab, n = label(ink, structure=np.ones((3, 3)))
    if n:
        sizes = np.bincount(lab.ravel())
        small = sizes <= min_speck_px
        small[0] = False
        ink = ink & ~small[lab]
    skel = skeletonize(ink)
    _check_line_drawing(ink, skel)
    h, w = skel.shape
    rr, cc = np.nonzero(skel)
    idx = np.full(skel.shape, -1, dtype=np.int64)
    idx[rr, cc] = np.arange(len(rr))
    a_list, b_list = [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r2, c2 = rr + dr, cc + dc
        ok = (r2 >= 0) & (r2 < h) & (c2 >= 0) & (c2 < w)
        j = np.full(len(rr), -1, dtype=np.int64)
        j[ok] = idx[r2[ok], c2[ok]]
        m = j >= 0
        if dr == 1 and dc != 0:
            # Skip a diagonal step where a 4-connected path already joins the pixels.
            via1 = np.zeros(len(rr), dtype=bool)
            via2 = np.zeros(len(rr), dtype=bool)
            o1 = ok & (rr + 1 < h)
            via1[o1] = skel[(rr + 1)[o1], cc[o1]]
            c3 = cc + dc
            o2 = (c3 >= 0) & (c3 < w)
            via2[o2] = skel[rr[o2], c3[o2]]
            m &= ~(via1 | via2)
        a_list.append(np.flatnonzero(m))
        b_list.append(j[m])
    a = np.concatenate(a_list)
    b = np.concatenate(b_list)
    pts = np.stack([cc + 0.5, rr + 0.5], axis=1).astype(np.float64)
    deg = np.bincount(np.concatenate([a, b]), minlength=len(rr))
    # Spurs: short branches from a junction to a free end, left by thinning
    # thick or ragged strokes. Shorter than about one stroke width: dropped.
    spur = 1.5 * float(ink.sum()) / max(len(rr), 1) + 2.0
    strokes = []
    for segs, fwd in chain(a, b):
        nodes = [a[s] if f else b[s] for s, f in zip(segs, fwd)]
        nodes.append(b[segs[-1]] if fwd[-1] else a[segs[-1]])
        d0, d1 = deg[nodes[0]], deg[nodes[-1]]
        q = pts[nodes]
        if ((d0 == 1 and d1 >= 3) or (d1 == 1 and d0 >= 3)) and stroke_length(q) < spur:
            continue
        if len(q) >= 5:  # soften the pixel staircase of the skeleton
            closed = nodes[0] == nodes[-1]
            q = gaussian_filter1d(q, 1.0, axis=0, mode="wrap" if closed else "nearest")
        strokes.append(Stroke(q, "user"))
    # Isolated single skeleton pixels (dots) become one-point strokes.
    lonely = np.flatnonzero(deg == 0)
    strokes.extend(Stroke(pts[[i]], "user") for i in lonely.tolist())
    return strokes


def normalize_user_sketch(image, config: SketchConfig = SketchConfig(), max_side: int = MAX_INPUT_SIDE,
                          fit: bool = False) -> np.ndarray:
    """A hand-drawn sketch in the framing, line width and contrast of rendered ones.

    image: a path (PNG, JPEG or anything PIL reads), a PIL image, or an array
    (h, w), (h, w, 3) or (h, w, 4) (uint8 or float in [0, 1]). Dark, light or
    coloured strokes on a plain or unevenly lit background of any colour, or
    opaque strokes on a transparent background; inputs above ``max_side`` px a side
    (2048 by default; the service uses twice the sketch size, which costs a quarter of
    the time on a 512 px canvas) are box-reduced first. Returns (size, size) float32 in
    [0, 1], white = 1.

    Framing: with ``config.framing == "body"`` and not ``fit``, the image is the body
    window (its longer side spans ``config.window``'s side, centred), as the designer's
    canvas over the mannequin is; otherwise the fit rule frames the drawing.
    Raises :class:`SketchImageError` for a non-image, an empty or photo-like image.
    """
    from scipy.ndimage import gaussian_filter

    strength = ink_map(image, max_side)
    # A light blur evens out JPEG ringing and ragged edges before thresholding.
    sigma = 0.6 * max(1.0, max(strength.shape) / 512)
    ink = _binarize(gaussian_filter(strength, sigma))
    ink, factor = _reduce_keep_ink(ink)
    strokes = skeleton_strokes(ink)
    if not strokes:
        raise SketchImageError("no strokes found: the image is empty")
    if fit or config.framing == "fit":
        return draw_strokes(fit_strokes(strokes, config, y_up=False), config)
    return draw_strokes(canvas_strokes(strokes, strength.shape, factor, config), config)


def canvas_strokes(strokes: list[Stroke], shape: tuple[int, int], factor: int, config: SketchConfig) -> list[Stroke]:
    """Skeleton strokes of an (h, w) canvas, reduced by ``factor``, at the canvas's scale.

    The canvas's longer side spans the output image (the body window), centred; a
    point at skeleton pixel (c, r) is at canvas position ((c, r) + 0.5) * factor.
    """
    h, w = shape
    k = float(config.size) / max(h, w)
    off = 0.5 * (float(config.size) - k * np.array([w, h], dtype=np.float64))
    return [Stroke((st.points + 0.5) * factor * k + off, st.kind, st.width) for st in strokes]
