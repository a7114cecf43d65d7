"""Strokes, the framing rules and anti-aliased line drawing.

The framing rules (the same for rendered and hand-drawn sketches)
-----------------------------------------------------------------
**Body** (the default, ``SketchConfig.framing = "body"``): the image is a fixed
square window of the body's frame, ``SketchConfig.window`` = (centre x, centre z,
side) in metres, seen from the front: a fixed pixels-per-metre (size / side, 140
px/m for 224 px over 1.6 m) and a fixed origin. A drape's strokes (metres) are
placed by :func:`window_transform`; a hand-drawn sketch is read at the canvas's
scale (its canvas *is* the window, and the designer draws over the mannequin that
the canvas shows at the same scale). The drawing keeps absolute size and position:
the same garment 20 % larger gives a drawing 20 % larger, a long skirt reaches
lower on the image, and the body's size is in the picture. This is the paper's
centred-and-cropped patch at a fixed scale.

**Fit** (``"fit"``, and :func:`fit_strokes`): uniform scale so that the bounding
box diagonal of all stroke centre lines spans ``fill * size`` pixels, centred. It
keeps proportions and loses absolute size and position. Stores made before the
body framing hold such sketches (their sketch identity says so); a scale-free user
drawing can be framed this way on request (the service's "fit" option).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw

from garment_ops.errors import GarmentError

from .config import SketchConfig

__all__ = ["Stroke", "draw_polylines", "draw_strokes", "fit_strokes", "frame_strokes", "frame_transform", "stroke_length",
           "window_transform"]


@dataclass(frozen=True)
class Stroke:
    """An open or closed polyline.

    points: (m, 2) float64; in world units (x right, z up) before framing, in
    image pixels (col, row; row 0 at the top) after. kind: "contour",
    "suggestive", "boundary" or "user". width: optional (m,) line width per
    point in output pixels (None: ``SketchConfig.line_width``).
    """

    points: np.ndarray
    kind: str
    width: np.ndarray | None = None


def stroke_length(points: np.ndarray) -> float:
    """Polyline length of ``points`` (m, 2)."""
    if len(points) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def frame_transform(lo: np.ndarray, hi: np.ndarray, config: SketchConfig, y_up: bool = True, size: float | None = None) -> tuple[float, np.ndarray]:
    """The fit rule's similarity for a bounding box ``[lo, hi]`` (each (2,)).

    Returns ``(s, t)`` with pixel = ``s * (x, -y) + t`` for y-up input (or
    ``s * (x, y) + t`` when ``y_up`` is False). ``size`` overrides
    ``config.size`` (e.g. for a supersampled buffer).
    """
    side = float(config.size if size is None else size)
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    diag = float(np.hypot(*(hi - lo)))
    if not np.isfinite(diag) or diag <= 0:
        raise GarmentError("the drawing has no extent (all its lines lie in one point)")
    s = config.fill * side / diag
    c = 0.5 * (lo + hi)
    if y_up:
        c = np.array([c[0], -c[1]])
    t = np.array([0.5 * side, 0.5 * side]) - s * c
    return s, t


def window_transform(config: SketchConfig, size: float | None = None) -> tuple[float, np.ndarray]:
    """The body framing's map from world (x, z) metres to image pixels.

    Returns ``(s, t)`` with pixel (col, row) = ``s * (x, -z) + t``: ``s`` px per
    metre = side / window side, the window's centre at the image centre. ``size``
    overrides ``config.size`` (e.g. for a supersampled buffer).
    """
    side = float(config.size if size is None else size)
    cx, cz, w = (float(v) for v in config.window)
    s = side / w
    return s, np.array([0.5 * side - s * cx, 0.5 * side + s * cz])


def frame_strokes(strokes: list[Stroke], config: SketchConfig) -> list[Stroke]:
    """World strokes (x, z metres, y up) to image pixels by ``config.framing``."""
    if not strokes:
        raise GarmentError("nothing to draw: no visible lines")
    if config.framing == "fit":
        return fit_strokes(strokes, config)
    s, t = window_transform(config)
    flip = np.array([s, -s])
    return [Stroke(st.points * flip + t, st.kind, st.width) for st in strokes]


def fit_strokes(strokes: list[Stroke], config: SketchConfig, y_up: bool = True) -> list[Stroke]:
    """The fit rule: the strokes' joint bounding-box diagonal spans ``fill * size`` px, centred.

    ``y_up``: points are (x, y-up) world coordinates; False: image pixels (row down).
    """
    if not strokes:
        raise GarmentError("nothing to draw: no visible lines")
    allp = np.concatenate([st.points for st in strokes])
    s, t = frame_transform(allp.min(axis=0), allp.max(axis=0), config, y_up=y_up)
    flip = np.array([1.0, -1.0]) if y_up else np.array([1.0, 1.0])
    return [Stroke(st.points * flip * s + t, st.kind, st.width) for st in strokes]


def draw_strokes(strokes: list[Stroke], config: SketchConfig, width_scale: float = 1.0) -> np.ndarray:
    """Draw framed strokes as black anti-aliased lines on white.

    Lines are drawn with round caps and joints at ``config.supersample`` times
    the output size and box-filtered down. Returns (size, size) float32 in
    [0, 1], white = 1.
    """
    ss = int(config.supersample)
    side = int(config.size) * ss
    img = Image.new("L", (side, side), 255)
    draw = ImageDraw.Draw(img)
    base = config.line_width * width_scale
    for st in strokes:
        if len(st.points) == 0:
            continue
        keep = _decimate(st.points, 1.5)
        p = st.points[keep] * ss - 0.5  # PIL puts integer coordinates at pixel centres
        if st.width is None:
            _polyline(draw, p, base * ss)
        else:
            wid = st.width[keep] * width_scale * ss
            # Piecewise-constant width in short runs, joined by round caps.
            step = 4
            for a in range(0, max(len(p) - 1, 1), step):
                b = min(a + step, len(p) - 1)
                _polyline(draw, p[a : b + 1], float(wid[a : b + 1].mean()))
    small = img.reduce(ss) if ss > 1 else img
    return np.asarray(small, dtype=np.float32) / 255.0


def _decimate(points: np.ndarray, spacing: float) -> np.ndarray:
    """Indices of points about ``spacing`` px apart along a polyline (ends kept)."""
    if len(points) <= 2:
        return np.arange(len(points))
    d = np.diff(points, axis=0)
    arc = np.empty(len(points))
    arc[0] = 0.0
    np.cumsum(np.sqrt(np.add.reduce(d * d, axis=1)), out=arc[1:])  # np.linalg.norm's arithmetic
    bins = np.floor(arc / spacing).astype(np.int64)
    new_bin = np.empty(len(points), dtype=bool)
    new_bin[0] = True
    np.not_equal(bins[1:], bins[:-1], out=new_bin[1:])
    new_bin[-1] = True  # the last point is always kept
    return np.flatnonzero(new_bin)


def _polyline(draw: ImageDraw.ImageDraw, p: np.ndarray, width: float) -> None:
    r = 0.5 * width
    if width < 1.0:
        width, r = 1.0, 0.5
    if len(p) >= 2:
        draw.line(p.ravel().tolist(), fill=0, width=int(round(width)), joint="curve")
    (x0, y0), (x1, y1) = p[0].tolist(), p[-1].tolist()
    draw.ellipse([x0 - r, y0 - r, x0 + r, y0 + r], fill=0)
    draw.ellipse([x1 - r, y1 - r, x1 + r, y1 + r], fill=0)


def draw_polylines(strokes: list[Stroke], config: SketchConfig) -> np.ndarray:
    """:func:`draw_strokes` for strokes of the one width ``config.line_width`` (their
    ``width`` is not read), several times faster and nearly the same image.

    The same supersampled buffer, the same decimation, PIL's own wide segments and end
    caps; the round joints differ: PIL draws each as a pie slice, one Python call a
    joint, and this stamps PIL's own disk of the same radius at every joint in one numpy
    pass. The disk and the slice differ only where the two segments' rectangles already
    cover the disk, so a few supersampled pixels on the inner side of sharp turns
    differ (tests/test_sketch_user.py bounds what that does). Returns (size, size)
    float32 in [0, 1], white = 1."""
    ss = int(config.supersample)
    side = int(config.size) * ss
    img = Image.new("L", (side, side), 255)
    draw = ImageDraw.Draw(img)
    width = float(config.line_width) * ss
    r_cap = 0.5 * width
    if width < 1.0:
        width, r_cap = 1.0, 0.5
    iw = int(round(width))
    out = np.ones((int(config.size), int(config.size)), dtype=np.float32)
    p, lens = _decimated(strokes, 1.5)
    if len(p) == 0:
        return out
    p = p * ss - 0.5  # PIL puts integer coordinates at pixel centres
    last = np.cumsum(lens) - 1
    first = last - lens + 1
    flat = p.ravel().tolist()
    for a, b in zip(first[lens >= 2].tolist(), (last[lens >= 2] + 1).tolist()):
        draw.line(flat[2 * a : 2 * b], fill=0, width=iw)
    ends = p[np.concatenate([first, last])]
    joints = p[:0]
    if iw > 4:  # PIL's rule: no joints on lines of 4 px or less
        d = np.diff(p, axis=0)
        ang = np.degrees(np.arctan2(d[:, 0], -d[:, 1])) % 360
        inner = np.ones(len(p), dtype=bool)
        inner[first] = False
        inner[last] = False
        j = np.flatnonzero(inner)
        joints = p[j[ang[j - 1] != ang[j]]]  # a straight joint needs none
    # Only the box round the ink is read back from PIL (the copy costs more than the
    # drawing), its corners on the output grid so that reducing it reduces the image.
    m = r_cap + 2.0
    x0, y0 = (np.floor((p.min(axis=0) - m) / ss).clip(0, config.size) * ss).astype(int).tolist()
    x1, y1 = (np.ceil((p.max(axis=0) + m + 1) / ss).clip(0, config.size) * ss).astype(int).tolist()
    if x1 <= x0 or y1 <= y0:
        return out
    a = np.array(img.crop((x0, y0, x1, y1)))
    off = np.array([x0, y0], dtype=np.float64)
    _stamp_disks(a, joints - off, iw / 2 - 1, off)  # PIL's joint: width / 2 - 1
    _stamp_disks(a, ends - off, r_cap, off)
    small = Image.fromarray(a).reduce(ss) if ss > 1 else Image.fromarray(a)
    out[y0 // ss : y1 // ss, x0 // ss : x1 // ss] = np.asarray(small, dtype=np.float32) / 255.0
    return out


def _decimated(strokes: list[Stroke], spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Each stroke's points at :func:`_decimate`'s indices, all strokes in one pass:
    (n, 2) points of all of them one after another, and (k,) the count of each
    (strokes without points are left out)."""
    pts = [np.asarray(st.points, np.float64) for st in strokes if len(st.points)]
    if not pts:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    lens = np.array([len(q) for q in pts])
    allp = np.concatenate(pts)
    first = np.zeros(len(allp), dtype=bool)
    first[np.cumsum(lens)[:-1]] = True
    d = np.diff(allp, axis=0)
    step = np.sqrt(np.add.reduce(d * d, axis=1))
    step[first[1:]] = 0.0  # no step across two strokes
    arc = np.concatenate([[0.0], np.cumsum(step)])
    start = np.cumsum(lens) - lens
    arc -= np.repeat(arc[start], lens)
    bins = np.floor(arc / spacing).astype(np.int64)
    keep = np.empty(len(allp), dtype=bool)
    keep[0] = True
    np.not_equal(bins[1:], bins[:-1], out=keep[1:])
    keep |= first
    last = np.cumsum(lens) - 1
    keep[last] = True
    short = np.repeat(lens <= 2, lens)  # strokes of 1 or 2 points keep all of them
    keep |= short
    idx = np.cumsum(keep) - 1
    return allp[keep], np.diff(np.concatenate([[0], idx[last] + 1]))


_DISKS: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}


def _stamp_disks(a: np.ndarray, centres: np.ndarray, r: float, origin: np.ndarray) -> None:
    """Set to 0 (ink) in ``a`` (h, w) uint8 the disks that PIL's ``ellipse([x - r, y - r,
    x + r, y + r], fill=0)`` draws for each of ``centres`` (n, 2) (x, y) px, ``a``'s own
    pixels, on an image whose pixel (0, 0) is at ``origin`` (2,) (integers) of the one
    PIL would draw on: PIL casts the box to integers and fills a pattern that depends
    only on the box's integer size, so each pattern is drawn once by PIL and stamped at
    every box corner."""
    if len(centres) == 0:
        return
    lo = np.trunc(centres + origin - r).astype(np.int64)  # PIL's C cast of the box to int
    hi = np.trunc(centres + origin + r).astype(np.int64)
    size = hi - lo
    lo -= origin.astype(np.int64)
    h, w = a.shape
    code = size[:, 0] * 65536 + size[:, 1]
    for c in np.unique(code).tolist():
        key = (c // 65536, c % 65536)
        if key not in _DISKS:
            im = Image.new("1", (key[0] + 1, key[1] + 1), 0)
            ImageDraw.Draw(im).ellipse([0, 0, key[0], key[1]], fill=1)
            _DISKS[key] = tuple(np.nonzero(np.asarray(im)))  # (rows, cols) of the pattern
        rows, cols = _DISKS[key]
        sel = code == c
        rr = (lo[sel, 1:2] + rows[None, :]).ravel()
        cc = (lo[sel, 0:1] + cols[None, :]).ravel()
        ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        a[rr[ok], cc[ok]] = 0
