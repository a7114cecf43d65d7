"""Seeded augmentation: make rendered sketches look hand-made in different ways.

Per sketch, from one ``numpy.random.Generator``: the suggestive-contour
thresholds are jittered (more or fewer fold lines), short strokes are dropped
(with a random length threshold, and a few more at random), each stroke is
resampled, smoothed along its length and given a slow sideways wobble, the line
width is scaled for the whole sketch and varied between and along strokes, and
the finished image is blurred. Strokes may also overshoot their ends a little,
long lines are broken into a few strokes with small gaps, and the drawing is
turned by a degree or two. The same seed gives the same sketch.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .config import SketchConfig
from .strokes import Stroke, stroke_length

__all__ = ["jitter_config", "augment_strokes", "resample"]


def jitter_config(config: SketchConfig, rng: np.random.Generator) -> SketchConfig:
    """A copy of ``config`` with suggestive-contour thresholds jittered."""
    j = config.augment.threshold_jitter
    f_thr, f_ang = np.exp(rng.uniform(-j, j, size=2))
    ang = float(np.clip(config.sc_min_angle_deg * f_ang, 2.0, 60.0))
    return replace(config, sc_threshold=float(config.sc_threshold * f_thr), sc_min_angle_deg=ang)


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Resample a polyline (m, 2) at (about) uniform arc-length ``spacing``."""
    if len(points) < 2:
        return points.copy()
    d = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(d)]
    total = s[-1]
    if total <= 0:
        return points[:1].copy()
    n = max(2, int(np.ceil(total / spacing)) + 1)
    q = np.linspace(0.0, total, n)
    return np.stack([np.interp(q, s, points[:, 0]), np.interp(q, s, points[:, 1])], axis=1)


def augment_strokes(
    strokes: list[Stroke], config: SketchConfig, rng: np.random.Generator
) -> tuple[list[Stroke], float, float]:
    """Augment framed strokes (pixel coordinates).

    Returns ``(strokes, width_scale, blur_sigma)``; strokes carry per-point
    widths (relative to ``config.line_width``, before ``width_scale``).
    """
    from scipy.ndimage import gaussian_filter1d

    a = config.augment
    drop_thr = rng.uniform(*a.drop_short_px)
    smooth = rng.uniform(*a.smooth_px)
    wobble = rng.uniform(*a.wobble_px)
    width_scale = rng.uniform(*a.width_scale)
    blur = rng.uniform(*a.blur_px)
    overshoot = rng.uniform(*a.overshoot_px)
    break_rate = rng.uniform(0.0, a.breaks_per_100px)
    angle = np.deg2rad(rng.uniform(-a.rotate_deg, a.rotate_deg))
    shift = rng.uniform(-a.shift_px, a.shift_px, size=2)
    scale = float(np.exp(rng.uniform(-a.scale_jitter, a.scale_jitter)))
    if config.framing != "body":  # the fit rule re-frames the result: no shift or scaling to keep
        shift, scale = np.zeros(2), 1.0
    centre = np.array([0.5 * config.size, 0.5 * config.size])
    rot = scale * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    out: list[Stroke] = []
    for st in strokes:
        # Draw the same number of variates for every stroke: stable streams.
        u_drop, ph1, ph2, wl1, wl2, w_stroke, w_ph, u_over0, u_over1, u_break = rng.random(10)
        length = stroke_length(st.points)
        if length < drop_thr or (length < 40.0 and u_drop < a.drop_fraction):
            continue
        p = resample((st.points - centre) @ rot.T + centre + shift, 1.0)
        closed = np.linalg.norm(st.points[0] - st.points[-1]) < 1e-6 and len(p) > 4
        if smooth > 0 and len(p) > 3:
            p = gaussian_filter1d(p, smooth, axis=0, mode="wrap" if closed else "nearest")
        if overshoot > 0 and not closed and len(p) > 3:
            p = _extend(p, overshoot * u_over0, overshoot * u_over1)
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
        if wobble > 0 and len(p) > 3:
            tan = np.gradient(p, axis=0)
            nrm = np.stack([-tan[:, 1], tan[:, 0]], axis=1)
            nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-9)
            lam1, lam2 = 25.0 + 50.0 * wl1, 60.0 + 120.0 * wl2
            off = 0.6 * np.sin(2 * np.pi * (arc / lam1 + ph1)) + 0.4 * np.sin(2 * np.pi * (arc / lam2 + ph2))
            p = p + wobble * off[:, None] * nrm
        var = a.width_variation
        base = config.line_width * (1.0 + var * (2.0 * w_stroke - 1.0))
        along = 1.0 + 0.5 * var * np.sin(2 * np.pi * (arc / 80.0 + w_ph))
        width = np.maximum(base * along, 0.3)
        # A long line drawn as several strokes: break it with small gaps.
        n_breaks = int(break_rate * arc[-1] / 100.0 + u_break)
        if n_breaks and len(p) > 20:
            sub = np.random.default_rng(int(u_break * 2**31))
            cuts = np.sort(sub.uniform(0.1, 0.9, n_breaks)) * arc[-1]
            gap = sub.uniform(1.5, 4.0, n_breaks)
            keep = np.ones(len(p), dtype=bool)
            piece = np.zeros(len(p), dtype=np.int64)
            for c, g in zip(cuts, gap):
                keep &= np.abs(arc - c) > 0.5 * g
                piece += arc > c
            for k in np.unique(piece[keep]):
                m = keep & (piece == k)
                if m.sum() >= 2:
                    out.append(Stroke(p[m], st.kind, width[m]))
        else:
            out.append(Stroke(p, st.kind, width))
    if not out and strokes:  # never augment a sketch into an empty picture
        longest = max(strokes, key=lambda st: stroke_length(st.points))
        out.append(longest)
    return out, float(width_scale), float(blur)


def _extend(p: np.ndarray, before: float, after: float) -> np.ndarray:
    """Extend a polyline along its end tangents by ``before`` and ``after`` px."""
    t0 = p[0] - p[min(3, len(p) - 1)]
    t1 = p[-1] - p[max(len(p) - 4, 0)]
    t0 /= max(np.linalg.norm(t0), 1e-9)
    t1 /= max(np.linalg.norm(t1), 1e-9)
    head = [p[0] + t0 * d for d in np.arange(before, 0.0, -1.0)] if before >= 1.0 else []
    tail = [p[-1] + t1 * d for d in np.arange(1.0, after + 1e-9, 1.0)] if after >= 1.0 else []
    parts = [np.array(head).reshape(-1, 2), p, np.array(tail).reshape(-1, 2)]
    return np.concatenate(parts)
