"""Quality figures of a drape and the decision ok / failed with a reason code."""

from __future__ import annotations

import numpy as np

from .sewing import SewnMesh, weld_output
from .result import Quality, Tolerances


def signed_distance(points: np.ndarray, verts: np.ndarray, faces: np.ndarray, max_dist: float = 1.0,
                    device: str = "cpu") -> np.ndarray:
    """Signed distance (n,) metres of points to a closed mesh; negative inside (computed on Warp ``device``)."""
    import warp as wp

    from .kernels import signed_distance_kernel

    mesh = wp.Mesh(
        points=wp.array(np.asarray(verts, np.float32), dtype=wp.vec3, device=device),
        indices=wp.array(np.asarray(faces, np.int32).reshape(-1), dtype=wp.int32, device=device),
        support_winding_number=True,
    )
    pts = wp.array(np.asarray(points, np.float32), dtype=wp.vec3, device=device)
    out = wp.zeros(len(points), dtype=float, device=device)
    wp.launch(signed_distance_kernel, dim=len(points), inputs=[mesh.id, pts, float(max_dist)], outputs=[out], device=device)
    return out.numpy().astype(np.float64)


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """Unique undirected edges (e, 2) of a triangle mesh."""
    f = np.asarray(faces, np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=0)
    e.sort(axis=1)
    return np.unique(e, axis=0)


def self_intersections(points: np.ndarray, faces: np.ndarray, device: str = "cpu") -> int:
    """Number of (edge, triangle) pairs that cross, excluding neighbours (counted on Warp ``device``)."""
    import warp as wp

    from .kernels import edge_triangle_intersections_kernel

    p = np.asarray(points, np.float32)
    f = np.asarray(faces, np.int32)
    wpts = wp.array(p, dtype=wp.vec3, device=device)
    mesh = wp.Mesh(points=wpts, indices=wp.array(f.reshape(-1), dtype=wp.int32, device=device))
    edges = mesh_edges(f).astype(np.int32)
    hits = wp.zeros(len(edges), dtype=int, device=device)
    wp.launch(
        edge_triangle_intersections_kernel,
        dim=len(edges),
        inputs=[mesh.id, wpts, wp.array(f, dtype=int, device=device), wp.array(edges, dtype=int, device=device)],
        outputs=[hits],
        device=device,
    )
    return int(hits.numpy().sum())


def edge_strain(sewn: SewnMesh, qq: np.ndarray, *, pattern: bool = False) -> np.ndarray:
    """Strain len / rest - 1 of every template edge of the welded output ``qq``
    (n, 3): against the simulated rest shape (gathered edges pre-gathered), or
    with ``pattern=True`` against the pattern's own rest lengths (where gathers
    read as compression)."""
    e = mesh_edges(sewn.template_faces)
    r = sewn.pattern_rest_m if pattern else sewn.rest_m
    rest = np.linalg.norm(r[e[:, 0]] - r[e[:, 1]], axis=1)
    cur = np.linalg.norm(qq[e[:, 0]] - qq[e[:, 1]], axis=1)
    return cur / np.maximum(rest, 1e-9) - 1.0


def _point_polyline_distance(p: np.ndarray, line: np.ndarray) -> np.ndarray:
    best = np.full(len(p), np.inf)
    for a, b in zip(line[:-1], line[1:]):
        ab = b - a
        t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (a + t[:, None] * ab), axis=1))
    return best


def anchors(sample, sewn: SewnMesh, x0: np.ndarray) -> tuple[np.ndarray, float]:
    """Simulation vertices that must stay where they are worn, and the height
    (metres) where they belong.

    Skirt: the top edge of the waistband (placed at the waist). Shirt and
    kimono: front-to-back seam vertices above the armpit and inside the
    shoulder points (the shoulder seams); they belong at shoulder height.
    """
    m = sample.measurements
    z = x0[:, 2]
    if sample.garment_type == "skirt":
        idx = np.flatnonzero(z >= z.max() - 0.01)
        target = m.waist_z_cm / 100.0 if m is not None else float(z.max())
        return idx, float(target)
    if m is not None:
        sx = abs(m.shoulder_joint_cm[0]) / 100.0
        idx = np.flatnonzero((sewn.side == 0) & (np.abs(x0[:, 0]) <= sx) & (z >= m.armpit_z_cm / 100.0))
        target = m.shoulder_z_cm / 100.0
    else:
        idx = np.flatnonzero((sewn.side == 0) & (z >= z.max() - 0.08))
        target = float(z.max())
    if idx.size == 0:
        idx = np.flatnonzero(z >= z.max() - 0.05)
    return idx, float(target)


def sleeve_offset(sample, x0: np.ndarray, q: np.ndarray) -> float:
    """How far the sleeves are from the arms: for points along the upper arm
    (10 %..60 % of the way from the shoulder joint to the elbow), the distance
    to the nearest sleeve vertex (one placed beyond the shoulder joint); the
    largest over points and both arms, metres. 0 without sleeves. A sleeve that
    slid off leaves the upper arm uncovered and makes this large; a wide
    kimono sleeve hanging below the arm does not."""
    m = sample.measurements
    if sample.garment_type == "skirt" or m is None:
        return 0.0
    sh = np.asarray(m.shoulder_joint_cm, np.float64) / 100.0
    el = np.asarray(m.elbow_joint_cm, np.float64) / 100.0
    sx = abs(sh[0])
    worst = 0.0
    for sgn in (1.0, -1.0):
        sel = sgn * x0[:, 0] > sx
        if not np.any(sel):
            return float("inf")
        flip = np.array([sgn * np.sign(sh[0]), 1.0, 1.0])
        a, b = sh * flip, el * flip
        pts = a[None, :] + np.linspace(0.1, 0.6, 9)[:, None] * (b - a)[None, :]
        d = np.linalg.norm(q[sel][None, :, :] - pts[:, None, :], axis=2).min(axis=1)
        worst = max(worst, float(d.max()))
    return worst


def measure(
    sample,
    sewn: SewnMesh,
    x0: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    window_motion: float,
    body_verts: np.ndarray,
    body_faces: np.ndarray,
    seam_gap_before: float,
    tol: Tolerances,
    device: str = "cpu",
) -> Quality:
    """All figures of the final state ``q`` (nw, 3) with velocities ``qd`` (Warp queries on ``device``)."""
    qual = Quality(layout_seam_gap_m=float(seam_gap_before))
    finite = bool(np.all(np.isfinite(q)))
    qual.finite = finite
    if not finite:
        return qual
    qual.extent_m = float(np.max(np.ptp(q, axis=0)))
    sd = signed_distance(q, body_verts, body_faces, device=device)
    inside = -sd
    qual.inside_fraction = float(np.mean(inside > tol.inside_depth_m))
    qual.max_penetration_m = float(max(0.0, inside.max()))
    out, qual.seam_gap_m = weld_output(sewn, q)
    if len(sewn.spring_pairs):
        raw = q[sewn.weld]
        g = np.linalg.norm(raw[sewn.spring_pairs[:, 0]] - raw[sewn.spring_pairs[:, 1]], axis=1)
        names = np.array(sewn.spring_stitch)
        qual.seam_gaps_m = {str(n): float(g[names == n].max()) for n in dict.fromkeys(sewn.spring_stitch)}
    s = edge_strain(sewn, out)
    tens = np.maximum(s, 0.0)
    qual.strain_p99 = float(np.percentile(tens, 99))
    qual.strain_p999 = float(np.percentile(tens, 99.9))
    qual.strain_max = float(tens.max())
    qual.compression_p01 = float(np.percentile(edge_strain(sewn, out, pattern=True), 1))
    qual.self_intersections = self_intersections(q, sewn.faces, device=device)
    sp = np.linalg.norm(qd, axis=1)
    qual.mean_speed = float(sp.mean())
    qual.max_speed = float(sp.max())
    qual.window_motion_m = float(window_motion)
    idx, target = anchors(sample, sewn, x0)
    qual.anchor_drop_m = float(np.mean(x0[idx, 2] - q[idx, 2]))
    qual.anchor_z_m = float(np.mean(q[idx, 2]))
    qual.anchor_target_z_m = target
    qual.sleeve_offset_m = sleeve_offset(sample, x0, q)
    qual.on_arms = qual.sleeve_offset_m <= tol.max_sleeve_offset_m
    return qual


def classify(qual: Quality, tol: Tolerances, settled: bool) -> str | None:
    """The failure reason of a drape, or None when it is good. First match wins."""
    if not qual.finite or qual.extent_m > tol.explode_extent_m:
        return "exploded"
    if qual.anchor_drop_m > tol.max_anchor_drop_m or not qual.on_arms:
        return "slid_off"
    if qual.seam_gap_m > tol.max_seam_gap_m:
        return "seam_open"
    if qual.inside_fraction > tol.max_inside_fraction or qual.max_penetration_m > tol.max_penetration_m:
        return "penetration"
    if qual.strain_p99 > tol.max_strain_p99 or qual.strain_p999 > tol.max_strain_p999:
        return "overstretched"
    if qual.self_intersections > tol.max_self_intersections:
        return "self_intersection"
    if not settled or qual.mean_speed > tol.max_mean_speed or qual.window_motion_m > tol.max_window_motion_m:
        return "not_static"
    for figure, bound in ((qual.equilibrium_mean_m, tol.max_equilibrium_mean_m),
                          (qual.equilibrium_p95_m, tol.max_equilibrium_p95_m)):
        if bound is not None and not figure <= bound:  # NaN (not checked) fails a gate that was asked for
            return "not_static"
    return None


def hem_profile(verts: np.ndarray, resolution: str = "default", bins: int = 72) -> np.ndarray:
    """Radius (bins,) metres of a skirt's hem around the vertical axis through
    the waistband centre, by angle: the hem vertices (the panels' ``hem`` edges
    in the template) binned by azimuth, the outermost one per bin."""
    from garment_ops.patterns import template

    tpl = template("skirt", resolution)
    hem = np.concatenate([tpl.edge_ids(p, "hem") for p in ("skirt_front", "skirt_back")])
    band = np.concatenate([tpl.edge_ids(p, "band_top") for p in ("band_front", "band_back")])
    c = verts[band, :2].mean(axis=0)
    d = verts[hem, :2] - c
    theta = np.arctan2(d[:, 1], d[:, 0])
    r = np.linalg.norm(d, axis=1)
    k = np.minimum(((theta + np.pi) / (2 * np.pi) * bins).astype(int), bins - 1)
    prof = np.full(bins, np.nan)
    np.fmax.at(prof, k, r)
    ok = np.isfinite(prof)
    idx = np.arange(bins)
    return np.interp(idx, idx[ok], prof[ok], period=bins)


def fold_count(profile: np.ndarray, window: int = 13) -> int:
    """Folds round the hem: upward crossings of the radius through its moving
    average (a fold is one outward and one inward swing)."""
    pad = window // 2
    smooth = np.convolve(np.r_[profile[-pad:], profile, profile[:pad]], np.ones(window) / window, "valid")
    dev = profile - smooth
    return int(np.sum((np.roll(dev, 1) < 0) & (dev >= 0)))
