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

import itertools
from pathlib import Path

import numpy as np

from .config import SketchConfig
from .contours import chain
from .io import SketchImageError, open_image
from .strokes import Stroke, draw_polylines, fit_strokes, stroke_length

__all__ = ["canvas_strokes", "ink_map", "normalize_user_sketch", "skeleton_strokes", "smooth_polylines"]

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
    """(h, w, c) float32 colour in [0, 1] and an optional (h, w) alpha in [0, 1].

    c is 3, or 1 where the three colour channels are equal (a greyscale drawing, a canvas
    of black strokes): every step after this treats the channels alike and takes their
    maximum, so one channel gives the same result at a third of the cost."""
    from PIL import Image

    if isinstance(image, (str, Path)):
        image = open_image(image)
    if isinstance(image, Image.Image):
        has_alpha = image.mode in ("RGBA", "LA", "PA") or (image.mode == "P" and "transparency" in image.info)
        if image.mode in ("L", "LA"):
            im = image  # a grey image is RGB with three equal channels: keep one
        else:
            im = image.convert("RGBA" if has_alpha else "RGB")
        factor = int(np.ceil(max(im.size) / max_side))
        if factor > 1:  # a box filter keeps thin strokes as fainter lines
            im = im.reduce(factor)
        a = np.asarray(im)
        if a.ndim == 2:
            a = a[..., None]
        a = _one_channel_if_grey(a, has_alpha).astype(np.float32) / 255.0
    else:
        a = np.asarray(image)
        if a.dtype == np.uint8:
            a = a.astype(np.float32) / 255.0
        a = a.astype(np.float32)
        if a.ndim == 2:
            a = a[..., None]
        if a.ndim != 3 or a.shape[2] not in (1, 3, 4) or (a.shape[2] == 1 and np.asarray(image).ndim == 3):
            raise SketchImageError(f"an image array must be (h, w), (h, w, 3) or (h, w, 4), got {np.shape(image)}")
        factor = int(np.ceil(max(a.shape[:2]) / max_side))
        if factor > 1:
            h2, w2 = a.shape[0] // factor * factor, a.shape[1] // factor * factor
            a = a[:h2, :w2].reshape(h2 // factor, factor, w2 // factor, factor, -1).mean(axis=(1, 3))
        has_alpha = a.shape[2] == 4
        a = _one_channel_if_grey(a, has_alpha)
    if a.shape[0] < 8 or a.shape[1] < 8:
        raise SketchImageError(f"the image is too small ({a.shape[1]}x{a.shape[0]} px)")
    if not np.all(np.isfinite(a)):
        raise SketchImageError("the image contains NaN or infinite values")
    if has_alpha:
        return a[..., :-1], a[..., -1]
    return a, None


def _one_channel_if_grey(a: np.ndarray, has_alpha: bool) -> np.ndarray:
    """(h, w, k) colour (+ alpha last when ``has_alpha``) -> the same with the colour cut
    to one channel when all colour channels are equal."""
    nc = a.shape[2] - int(has_alpha)
    if nc == 3 and np.array_equal(a[..., 0], a[..., 1]) and np.array_equal(a[..., 1], a[..., 2]):
        return a[..., [0, 3]] if has_alpha else a[..., :1]
    return a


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
    h, w, c = rgb.shape
    m = max(1, min(h, w) // 50)
    border = np.concatenate(
        [rgb[:m].reshape(-1, c), rgb[-m:].reshape(-1, c), rgb[:, :m].reshape(-1, c), rgb[:, -m:].reshape(-1, c)]
    )
    bg = np.median(border, axis=0)
    strength = _channel_max_abs(rgb - bg)
    field = _background_field(rgb, strength)
    if field is not None:
        strength = _channel_max_abs(rgb - field)
    return strength.astype(np.float32)


def _channel_max_abs(d: np.ndarray) -> np.ndarray:
    """max over the last axis of |d| for (h, w, c), c = 1 or 3: the same as
    ``np.abs(d).max(axis=-1)``, several times faster (numpy's reduction over a short last
    axis is slow)."""
    a = np.abs(d)
    if a.shape[-1] == 1:
        return a[..., 0]
    return np.maximum(np.maximum(a[..., 0], a[..., 1]), a[..., 2])


def _background_field(rgb: np.ndarray, strength: np.ndarray) -> np.ndarray | None:
    """A quadratic colour field (h, w, c) fitted to paper-like pixels, or None.

    Fitted on every ``step``-th pixel of every ``step``-th row (about 96 x 96 samples), by
    least squares through the normal equations (6 unknowns per channel), twice, keeping
    the samples within 4 median absolute residuals of the first fit. The samples lie on
    a grid, so the normal equations are sums of u^a v^b over the kept samples: moments
    of the (rows, cols) keep mask between powers of v and of u, two small matrix
    products instead of a (samples, 6) basis."""
    h, w, c = rgb.shape
    step = max(1, int(max(h, w) // 96))
    sub = rgb[::step, ::step]
    sub_s = strength[::step, ::step]
    uu = (np.arange(0, w, step) / max(w - 1, 1)) * 2 - 1
    vv = (np.arange(0, h, step) / max(h - 1, 1)) * 2 - 1
    up = uu[None, :] ** np.arange(5)[:, None]  # (5, cols): u^0 .. u^4
    vp = vv[None, :] ** np.arange(5)[:, None]  # (5, rows)
    keep = sub_s <= np.percentile(sub_s, 60)  # ink is at most a quarter of the page
    if keep.sum() < 20:
        return None
    for _ in range(2):
        coef = _grid_least_squares(up, vp, keep, sub)
        res = _channel_max_abs(sub - _quadratic(coef, uu, vv))
        mad = np.median(res[keep]) + 1e-3
        keep = res < 4.0 * mad + 0.02
        if keep.sum() < 20:
            return None
    uu = (np.arange(w) / max(w - 1, 1)) * 2 - 1
    vv = (np.arange(h) / max(h - 1, 1)) * 2 - 1
    out = np.empty((h, w, c), dtype=np.float32)
    for ch in range(c):
        k = coef[:, ch]
        row = (k[0] + k[1] * uu + k[3] * uu * uu).astype(np.float32)
        out[..., ch] = row[None, :] + ((k[2] + k[5] * vv) * vv).astype(np.float32)[:, None]
        out[..., ch] += (k[4] * vv).astype(np.float32)[:, None] * uu.astype(np.float32)[None, :]
    return out


_POWERS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))
"""(power of u, power of v) of the quadratic's six terms: 1, u, v, u^2, u v, v^2."""


def _quadratic(coef: np.ndarray, uu: np.ndarray, vv: np.ndarray) -> np.ndarray:
    """The quadratic of ``coef`` (6, c) on the grid ``vv`` (rows,) x ``uu`` (cols,):
    (rows, cols, c) float64."""
    u, v = uu[None, :, None], vv[:, None, None]
    return coef[0] + coef[1] * u + coef[2] * v + coef[3] * (u * u) + coef[4] * (u * v) + coef[5] * (v * v)


def _grid_least_squares(up: np.ndarray, vp: np.ndarray, keep: np.ndarray, sub: np.ndarray) -> np.ndarray:
    """The quadratic (6, c) fitted by least squares to ``sub`` (rows, cols, c) where
    ``keep`` (rows, cols) is set; ``up`` (5, cols), ``vp`` (5, rows): the powers 0..4 of
    the grid's u and v. The same as :func:`_least_squares` on the kept samples' basis
    (to rounding), which it falls back to when the samples do not pin the quadratic down."""
    wk = keep.astype(np.float64)
    m = vp @ wk @ up.T  # m[b, a] = sum of u^a v^b over the kept samples
    g = np.array([[m[bi + bj, ai + aj] for aj, bj in _POWERS] for ai, bi in _POWERS])
    rhs = np.empty((6, sub.shape[2]))
    for ch in range(sub.shape[2]):
        n = vp[:3] @ (wk * sub[..., ch]) @ up[:3].T
        rhs[:, ch] = [n[b, a] for a, b in _POWERS]
    if np.linalg.cond(g) < 1e8:
        return np.linalg.solve(g, rhs)
    u = np.broadcast_to(up[1][None, :], keep.shape)[keep]
    v = np.broadcast_to(vp[1][:, None], keep.shape)[keep]
    basis = np.stack([u ** a * v ** b for a, b in _POWERS], axis=1)
    return _least_squares(basis, sub[keep])


def _least_squares(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """argmin_x |a x - b| for (n, 6) a and (n, c) b through the normal equations (a few
    times faster than ``np.linalg.lstsq``; the same to ~1e-12 on this well-conditioned
    basis), falling back to lstsq when the samples do not pin the quadratic down."""
    a64, b64 = a.astype(np.float64), b.astype(np.float64)
    g = a64.T @ a64
    if np.linalg.cond(g) < 1e8:
        return np.linalg.solve(g, a64.T @ b64)
    return np.linalg.lstsq(a, b, rcond=None)[0]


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


def _check_line_drawing(ink: np.ndarray, skel: np.ndarray, sizes: np.ndarray) -> None:
    """Raise unless ``ink`` (h, w) bool, thinned to ``skel``, is a line drawing;
    ``sizes``: the pixel count of each 8-connected piece of ``ink``."""
    n = len(sizes)
    if n == 0 or skel.sum() == 0:
        raise SketchImageError("no strokes found: the image is empty")
    specks = int(np.sum(sizes <= 4))
    if n > 300 and specks > 0.5 * n:
        raise SketchImageError(
            f"this looks like a photo or noise, not a line drawing ({n} separate specks of ink)"
        )
    # Stroke width along the centre lines, relative to the drawing's size:
    # a few per cent for line drawings, tens of per cent for filled shapes.
    from scipy.ndimage import distance_transform_edt

    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    extent = float(np.hypot(r1 - r0, c1 - c0))
    # the distance transform of the ink's bounding box (one background pixel round it) is
    # the whole image's there: everything outside is background
    box = np.zeros((r1 - r0 + 2, c1 - c0 + 2), dtype=bool)
    box[1:-1, 1:-1] = ink[r0:r1, c0:c1]
    if not _has_ink_square(box, 2 * int(0.5 * MAX_WIDTH_FRACTION * extent / np.sqrt(2)) + 1):
        return  # no pixel is that far inside the ink: the strokes are narrower than the limit
    width = 2.0 * float(np.median(distance_transform_edt(box)[1:-1, 1:-1][skel[r0:r1, c0:c1]]))
    if width > MAX_WIDTH_FRACTION * extent:
        raise SketchImageError(
            "this looks like a filled shape or a photo, not a line drawing "
            f"(strokes {width:.0f} px wide on a drawing {extent:.0f} px across)"
        )


def _has_ink_square(ink: np.ndarray, side: int) -> bool:
    """Whether ``ink`` (h, w) bool holds a ``side`` x ``side`` square of ink pixels (a
    summed-area table). A pixel more than r px from the background (Euclidean, as the
    distance transform measures) is the centre of such a square of side
    2 floor(r / sqrt 2) + 1, so without one no pixel is that deep inside the ink."""
    h, w = ink.shape
    if side > min(h, w):
        return False
    sat = np.zeros((h + 1, w + 1), dtype=np.int32)
    np.cumsum(np.cumsum(ink, axis=0, dtype=np.int32), axis=1, out=sat[1:, 1:])
    win = sat[side:, side:] - sat[:-side, side:] - sat[side:, :-side] + sat[:-side, :-side]
    return bool((win == side * side).any())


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
    from scipy.ndimage import label
    from skimage.morphology import skeletonize

    # Everything below is local: on the ink's bounding box with a margin of background it
    # gives what it gives on the whole image, in a fraction of the pixels.
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    if len(rows) == 0:
        _check_line_drawing(ink, ink, np.zeros(0, dtype=np.int64))  # raises: no strokes
    r0, c0 = max(int(rows[0]) - 2, 0), max(int(cols[0]) - 2, 0)
    ink = ink[r0 : int(rows[-1]) + 3, c0 : int(cols[-1]) + 3]
    shift = np.array([c0, r0], dtype=np.float64)
    lab, n = label(ink, structure=np.ones((3, 3)))
    sizes = np.bincount(lab.ravel(), minlength=n + 1)
    small = sizes <= min_speck_px
    small[0] = False
    if small.any():
        ink = ink & ~small[lab]
    skel = skeletonize(ink)
    _check_line_drawing(ink, skel, sizes[1:][~small[1:]])  # the pieces left: those of the cleaned ink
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
    pts = np.stack([cc + 0.5, rr + 0.5], axis=1).astype(np.float64) + shift
    deg = np.bincount(np.concatenate([a, b]), minlength=len(rr))
    # Spurs: short branches from a junction to a free end, left by thinning
    # thick or ragged strokes. Shorter than about one stroke width: dropped.
    spur = 1.5 * float(ink.sum()) / max(len(rr), 1) + 2.0
    lines, closed = _chained_lines(a, b, deg, pts, spur)
    # soften the pixel staircase of the skeleton (lines of 5 points or more)
    strokes = [Stroke(q, "user") for q in smooth_polylines(lines, closed, 1.0, min_points=5)]
    # Isolated single skeleton pixels (dots) become one-point strokes.
    lonely = np.flatnonzero(deg == 0)
    strokes.extend(Stroke(pts[[i]], "user") for i in lonely.tolist())
    return strokes


def _chained_lines(a: np.ndarray, b: np.ndarray, deg: np.ndarray, pts: np.ndarray,
                   spur: float) -> tuple[list[np.ndarray], list[bool]]:
    """The skeleton's edges (a[k], b[k]) chained into polylines of ``pts`` (n, 2), less the
    spurs (a free end to a junction, shorter than ``spur`` px): their points and whether
    each is closed. The chains' nodes, lengths and end degrees in one numpy pass."""
    chains = chain(a, b)
    if not chains:
        return [], []
    seg = np.array(list(itertools.chain.from_iterable(segs for segs, _ in chains)), dtype=np.int64)
    fwd = np.array(list(itertools.chain.from_iterable(fw for _, fw in chains)), dtype=bool)
    n_seg = np.array([len(segs) for segs, _ in chains])
    last = np.cumsum(n_seg) - 1
    start_node = np.where(fwd, a[seg], b[seg])
    end_node = np.where(fwd[last], b[seg[last]], a[seg[last]])
    nodes = np.insert(start_node, last + 1, end_node)  # each chain's nodes, its end node last
    n_pts = n_seg + 1
    first = np.cumsum(n_pts) - n_pts
    q = pts[nodes]
    step = np.linalg.norm(np.diff(q, axis=0), axis=1)
    length = np.add.reduceat(np.append(step, 0.0), first) - np.append(step, 0.0)[first + n_pts - 1]
    d0, d1 = deg[nodes[first]], deg[nodes[first + n_pts - 1]]
    is_spur = (((d0 == 1) & (d1 >= 3)) | ((d1 == 1) & (d0 >= 3))) & (length < spur)
    is_closed = nodes[first] == nodes[first + n_pts - 1]
    keep = np.flatnonzero(~is_spur).tolist()
    f_l, n_l = first.tolist(), n_pts.tolist()
    return [q[f_l[i] : f_l[i] + n_l[i]] for i in keep], is_closed[keep].tolist()


def smooth_polylines(lines: list[np.ndarray], closed: list[bool], sigma: float, min_points: int = 1) -> list[np.ndarray]:
    """Gaussian smoothing of many polylines at once, each along its own length: the same
    as ``scipy.ndimage.gaussian_filter1d(q, sigma, axis=0, mode="wrap" if closed else
    "nearest")`` on each (m, d) polyline q (equal to the last bit: the same kernel, summed
    in the same order), in one vectorised pass. Lines of fewer than ``min_points`` points
    are returned as they are."""
    out = list(lines)
    todo = [i for i, q in enumerate(lines) if len(q) >= min_points and len(q) > 0]
    if not todo:
        return out
    radius = int(4.0 * float(sigma) + 0.5)  # scipy's truncate=4.0
    x = np.arange(-radius, radius + 1)
    phi = np.exp(-0.5 / (float(sigma) * float(sigma)) * x**2)
    phi = phi / phi.sum()
    lens = np.array([len(lines[i]) for i in todo])
    starts = np.concatenate([[0], np.cumsum(lens)[:-1]])
    pts = np.concatenate([np.asarray(lines[i], np.float64) for i in todo])
    n = len(pts)
    length = np.repeat(lens, lens)
    first = np.repeat(starts, lens)
    pos = np.arange(n) - first
    wrap = np.repeat(np.array([closed[i] for i in todo], bool), lens)

    def at(k: int) -> np.ndarray:  # the point k steps along each point's own line
        j = pos + k
        j = np.where(wrap, np.mod(j, length), np.clip(j, 0, length - 1))
        return pts[first + j]

    acc = pts * phi[radius]
    for k in range(radius, 0, -1):  # scipy's symmetric-kernel order: outermost pair first
        acc = acc + (at(-k) + at(k)) * phi[radius + k]
    for i, s, m in zip(todo, starts.tolist(), lens.tolist()):
        out[i] = acc[s : s + m]
    return out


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
        return draw_polylines(fit_strokes(strokes, config, y_up=False), config)
    return draw_polylines(canvas_strokes(strokes, strength.shape, factor, config), config)


def canvas_strokes(strokes: list[Stroke], shape: tuple[int, int], factor: int, config: SketchConfig) -> list[Stroke]:
    """Skeleton strokes of an (h, w) canvas, reduced by ``factor``, at the canvas's scale.

    The canvas's longer side spans the output image (the body window), centred; a
    point at skeleton pixel (c, r) is at canvas position ((c, r) + 0.5) * factor.
    """
    h, w = shape
    k = float(config.size) / max(h, w)
    off = 0.5 * (float(config.size) - k * np.array([w, h], dtype=np.float64))
    return [Stroke((st.points + 0.5) * factor * k + off, st.kind, st.width) for st in strokes]
