"""From a triangle mesh to a frontal line drawing.

Camera: orthographic, frontal, looking along +y from y = -inf (the body faces
-y). Image right is world +x (the model's left), image up is world +z. The view
vector from the surface to the eye is therefore ``(0, -1, 0)`` everywhere.

Pipeline: curvature -> line segments on faces (occluding contours, suggestive
contours, boundary edges) -> polylines -> samples every z-buffer pixel ->
hidden-line test against a z-buffer at ``zbuffer_scale`` x the output size ->
visible runs as strokes -> framing -> (augmentation) -> anti-aliased drawing.
"""

from __future__ import annotations

import numpy as np

from garment_ops.errors import GarmentError

from .augment import augment_strokes, jitter_config
from .config import SketchConfig
from .contours import Segments, boundary_segments, chain, mesh_edges, suggestive_mask, zero_set
from .curvature import Curvature, check_mesh, curvature, face_normals, taubin_smooth, weld
from .strokes import Stroke, draw_strokes, fit_strokes, frame_strokes, frame_transform, stroke_length
from .visibility import rasterize_depth, visible

__all__ = ["VIEW", "extract_strokes", "output_scale", "render_sketch"]

VIEW = np.array([0.0, -1.0, 0.0])
"""Unit vector from the surface towards the (orthographic, frontal) eye."""


def extract_strokes(
    verts: np.ndarray,
    faces: np.ndarray,
    config: SketchConfig = SketchConfig(),
    curv: Curvature | None = None,
) -> list[Stroke]:
    """The visible lines of a mesh seen from the front, as world-space strokes.

    verts: (n, 3) float, any length unit (metres for drapes); faces: (m, 3) int.
    Returns strokes whose points are (x, z) in the mesh's unit, kinds
    "contour", "suggestive" and "boundary". ``curv`` may pass a precomputed
    :func:`curvature` of exactly these vertices (by default the mesh is first
    welded, ``config.weld_tolerance``, and its curvature is that of the mesh
    after ``config.curvature_smoothing`` Taubin iterations).
    Raises :class:`~garment_ops.errors.MeshError` on bad meshes.
    """
    v, f = check_mesh(verts, faces)
    if curv is None:
        v, f = weld(v, f, config.weld_tolerance)
    vs = taubin_smooth(v, f, config.curvature_smoothing)
    if curv is None:
        curv = curvature(vs, f)
    fn, area = face_normals(vs, f)
    xz = v[:, [0, 2]]
    lo, hi = xz.min(axis=0), xz.max(axis=0)
    extent = float(np.hypot(*(hi - lo)))
    medges = mesh_edges(f, len(v))

    sets: list[tuple[str, Segments]] = []
    if config.contours:
        sets.append(("contour", zero_set(v, f, medges, curv.normals @ VIEW)))
    if config.suggestive:
        kr, mask = suggestive_mask(vs, f, fn, area, curv, VIEW, extent, config.sc_threshold, config.sc_min_angle_deg)
        sets.append(("suggestive", zero_set(v, f, medges, kr, mask)))
    if config.boundaries:
        sets.append(("boundary", boundary_segments(v, medges)))

    zside = int(config.size) * int(config.zbuffer_scale)
    s, t = frame_transform(lo, hi, config, size=zside)

    def to_px(p: np.ndarray) -> np.ndarray:
        return np.stack([s * p[:, 0] + t[0], -s * p[:, 2] + t[1]], axis=1)

    zb = rasterize_depth(to_px(v), v[:, 1], f, (zside, zside))
    eps = 1.0 / s  # one z-buffer pixel, in mesh units
    s_out = output_scale(config, extent)
    min_len = config.min_stroke_px / s_out

    strokes: list[Stroke] = []
    for kind, seg in sets:
        if len(seg) == 0:
            continue
        kind_min = max(min_len, config.min_suggestive_px / s_out) if kind == "suggestive" else min_len
        strokes.extend(_visible_runs(kind, seg, f, zb, to_px, s, eps, kind_min))
    return strokes


def output_scale(config: SketchConfig, extent: float) -> float:
    """Output pixels per mesh unit: fixed for the body framing (size / window side,
    metres), ``fill * size / extent`` for the fit framing (extent: the drawing's
    projected bounding-box diagonal)."""
    if config.framing == "body":
        return float(config.size) / float(config.window[2])
    return config.fill * config.size / extent


def _visible_runs(kind, seg: Segments, faces, zb, to_px, s, eps, min_len) -> list[Stroke]:
    polys = chain(seg.n0, seg.n1)
    sid = np.fromiter((i for p, _ in polys for i in p), dtype=np.int64)
    fwd = np.fromiter((d for _, ds in polys for d in ds), dtype=bool)
    lens = np.array([len(p) for p, _ in polys])
    pid = np.repeat(np.arange(len(polys)), lens)
    a = np.where(fwd[:, None], seg.p0[sid], seg.p1[sid])
    b = np.where(fwd[:, None], seg.p1[sid], seg.p0[sid])
    lpx = s * np.hypot(b[:, 0] - a[:, 0], b[:, 2] - a[:, 2])
    n = np.maximum(1, np.ceil(lpx)).astype(np.int64)
    last = np.r_[pid[1:] != pid[:-1], True]
    cnt = n + last
    k = np.repeat(np.arange(len(sid)), cnt)
    local = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    tt = (local / n[k])[:, None]
    p = a[k] + tt * (b[k] - a[k])
    face = seg.face[sid][k]
    poly = pid[k]
    vis = visible(zb, faces, to_px(p), p[:, 1], face, eps)
    brk = np.r_[True, (poly[1:] != poly[:-1]) | (vis[1:] != vis[:-1])]
    starts = np.flatnonzero(brk)
    ends = np.r_[starts[1:], len(p)]
    out = []
    xz = p[:, [0, 2]]
    for st, en in zip(starts.tolist(), ends.tolist()):
        if not vis[st] or en - st < 2:
            continue
        pts = xz[st:en]
        if stroke_length(pts) >= min_len:
            out.append(Stroke(pts, kind))
    return out


def render_sketch(
    verts: np.ndarray,
    faces: np.ndarray,
    config: SketchConfig = SketchConfig(),
    augment_seed: int | None = None,
) -> np.ndarray:
    """A frontal line drawing of a mesh: (size, size) float32 in [0, 1], white = 1.

    verts: (n, 3) metres in the body's frame (feet on z = 0, facing -y) for the body
    framing, which keeps size and position; any unit for the fit framing (scale-free).
    faces: (m, 3). With ``augment_seed`` the thresholds, strokes, line width, blur
    and (body framing) a small shift and scaling are varied by
    :mod:`~garment_ops.sketch.augment`, reproducibly.
    """
    if augment_seed is None:
        strokes = frame_strokes(extract_strokes(verts, faces, config), config)
        _check_in_window(strokes, config)
        img = draw_strokes(strokes, config)
        return _blur(img, config.blur_px)
    from garment_ops.limits import check_seed

    rng = np.random.default_rng(check_seed(augment_seed, "augment seed", high=None))
    jcfg = jitter_config(config, rng)
    strokes = frame_strokes(extract_strokes(verts, faces, jcfg), config)
    _check_in_window(strokes, config)
    strokes, width_scale, blur = augment_strokes(strokes, config, rng)
    if config.framing == "fit":
        strokes = fit_strokes(strokes, config, y_up=False)
    img = draw_strokes(strokes, config, width_scale)
    return _blur(img, blur)


def _check_in_window(strokes: list[Stroke], config: SketchConfig) -> None:
    """Body framing: refuse a mesh that would leave (almost) nothing in the window."""
    if config.framing != "body":
        return
    p = np.concatenate([st.points for st in strokes])
    inside = np.all((p >= 0) & (p <= config.size), axis=1).mean()
    if inside < 0.5:
        cx, cz, side = config.window
        raise GarmentError(
            f"the mesh lies {'mostly ' if inside > 0 else ''}outside the body window (x {cx - side / 2:g}..{cx + side / 2:g} m, "
            f"z {cz - side / 2:g}..{cz + side / 2:g} m): a drape in the body's frame, in metres, fits it; "
            "render other meshes with the fit framing (--framing fit)")


def _blur(img: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return img
    from scipy.ndimage import gaussian_filter

    return np.clip(gaussian_filter(img, sigma, mode="nearest"), 0.0, 1.0).astype(np.float32)
