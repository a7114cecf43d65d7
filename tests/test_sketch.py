"""Sketch rendering on analytic meshes with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from garment_ops.errors import GarmentError, MeshError
from garment_ops.sketch import (
    SketchConfig,
    curvature,
    extract_strokes,
    frame_transform,
    hog_descriptor,
    hog_distance,
    render_sketch,
)
from garment_ops.sketch.shapes import fold_cylinder, rotate_x, skirt, sphere, torus, tube

CFG = SketchConfig(framing="fit")  # analytic shapes of any size: the scale-free rule (body framing: test_sketch_framing)


def dark(img, level=0.5):
    """(k, 2) (col, row) pixel centres darker than ``level``."""
    r, c = np.nonzero(img < level)
    return np.stack([c + 0.5, r + 0.5], axis=1)


def pixel_transform(verts, faces, config=CFG):
    """World (x, z) -> pixel (col, row) exactly as the renderer frames its strokes."""
    pts = np.concatenate([st.points for st in extract_strokes(verts, faces, config)])
    s, t = frame_transform(pts.min(axis=0), pts.max(axis=0), config)
    return lambda xz: np.stack([s * xz[:, 0] + t[0], -s * xz[:, 1] + t[1]], axis=1)


def near(points, targets, tol):
    """For each point, whether some target lies within ``tol`` px."""
    from scipy.spatial import cKDTree

    d, _ = cKDTree(targets).query(points)
    return d <= tol


def test_curvature_sphere_and_cylinder():
    v, f = sphere(2.0, 48)
    c = curvature(v, f)
    assert np.median(c.k1) == pytest.approx(0.5, rel=0.08)
    assert np.median(c.k2) == pytest.approx(0.5, rel=0.08)
    # Outward normals on a sphere point away from the centre.
    assert np.all(np.einsum("ij,ij->i", c.normals, v) > 0)
    v, f = tube(0.25, 1.0, n_around=96, n_along=30)
    c = curvature(v, f)
    interior = (v[:, 2] < -0.1) & (v[:, 2] > -0.9)
    assert np.median(c.k1[interior]) == pytest.approx(4.0, rel=0.03)
    assert np.abs(np.median(c.k2[interior])) < 0.05
    # The principal direction of k1 runs around the tube (horizontal).
    assert np.median(np.abs(c.d1[interior, 2])) < 0.05


def test_sphere_gives_its_silhouette_and_no_suggestive_contours():
    v, f = sphere(0.3, 40)
    kinds = {st.kind for st in extract_strokes(v, f)}
    assert kinds == {"contour"}
    img = render_sketch(v, f, CFG)
    assert img.shape == (224, 224) and img.dtype == np.float32
    assert img.min() < 0.1 and img.max() == pytest.approx(1.0)
    px = dark(img)
    to_px = pixel_transform(v, f)
    centre = to_px(np.zeros((1, 2)))[0]
    radius = (to_px(np.array([[0.3, 0.0]])) - centre)[0, 0]
    r = np.linalg.norm(px - centre, axis=1)
    assert np.all(np.abs(r - radius) <= 2.0)
    # The whole circle is drawn (no hidden-line gaps on the silhouette).
    ang = np.arctan2(px[:, 1] - centre[1], px[:, 0] - centre[0])
    hist, _ = np.histogram(ang, bins=180, range=(-np.pi, np.pi))
    assert np.all(hist > 0)


def test_torus_gives_outer_silhouette_and_inner_contour():
    major, minor = 1.0, 0.35
    v, f = torus(major, minor)
    kinds = [st.kind for st in extract_strokes(v, f)]
    assert set(kinds) == {"contour"}
    img = render_sketch(v, f, CFG)
    px = dark(img)
    to_px = pixel_transform(v, f)
    centre = to_px(np.zeros((1, 2)))[0]
    scale = (to_px(np.array([[1.0, 0.0]])) - centre)[0, 0]
    r = np.linalg.norm(px - centre, axis=1)
    outer = np.abs(r - (major + minor) * scale) <= 2.0
    inner = np.abs(r - (major - minor) * scale) <= 2.0
    assert np.all(outer | inner)
    for ring in (outer, inner):
        ang = np.arctan2(px[ring, 1] - centre[1], px[ring, 0] - centre[0])
        hist, _ = np.histogram(ang, bins=90, range=(-np.pi, np.pi))
        assert np.all(hist > 0)


def _fold_inflections(k, radius, amp, phase, min_angle_deg):
    """World x of the inflections of r = R + a cos(k (theta - phase)) seen from -y."""
    th = np.linspace(-np.pi, 0.0, 200001)  # the front half (y < 0)
    r = radius + amp * np.cos(k * (th - phase))
    dr = -amp * k * np.sin(k * (th - phase))
    ddr = -amp * k * k * np.cos(k * (th - phase))
    kappa = r * r + 2 * dr * dr - r * ddr  # sign of the cross-section curvature
    x, y = r * np.cos(th), r * np.sin(th)
    tx, ty = dr * np.cos(th) - r * np.sin(th), dr * np.sin(th) + r * np.cos(th)
    nx, ny = ty, -tx  # outward for counter-clockwise theta
    ndv = -ny / np.hypot(nx, ny)
    zc = np.flatnonzero(np.sign(kappa[1:]) != np.sign(kappa[:-1]))
    ok = (ndv[zc] > 0.05) & (ndv[zc] < np.cos(np.deg2rad(min_angle_deg)))
    return x[zc[ok]]


def test_fold_cylinder_gives_fold_lines_at_the_folds():
    k, radius, amp, phase = 8, 0.2, 0.03, -np.pi / 2
    v, f = fold_cylinder(k=k, radius=radius, amplitude=amp, phase=phase)
    strokes = extract_strokes(v, f)
    sugg = [st for st in strokes if st.kind == "suggestive"]
    assert len(sugg) >= 4
    expected = _fold_inflections(k, radius, amp, phase, CFG.sc_min_angle_deg)
    central = expected[np.abs(expected) < 0.6 * radius]
    assert len(central) >= 4
    to_px = pixel_transform(v, f)
    img = render_sketch(v, f, CFG)
    row = img.shape[0] // 2
    cols = np.flatnonzero(img[row] < 0.5) + 0.5
    exp_px = to_px(np.stack([central, np.zeros_like(central)], axis=1))[:, 0]
    # Every central fold inflection is drawn, within 2 px, on the middle row...
    assert np.all(near(exp_px[:, None], cols[:, None], 2.0))
    # ...and every suggestive stroke there lies on a predicted fold line.
    xs = np.array([np.median(st.points[:, 0]) for st in sugg])
    xs = xs[np.abs(xs) < 0.6 * radius]
    fold_px = to_px(np.stack([xs, np.zeros_like(xs)], axis=1))[:, 0]
    all_px = to_px(np.stack([expected, np.zeros_like(expected)], axis=1))[:, 0]
    assert np.all(near(fold_px[:, None], all_px[:, None], 2.0))
    # The lines run the height of the cylinder (vertical folds).
    for st in sugg:
        assert np.ptp(st.points[:, 1]) > 0.8 * 0.5


def test_far_side_of_a_tilted_open_tube_is_hidden():
    radius, height, tilt = 0.2, 0.5, 25.0
    v0, f = tube(radius, height, n_around=96, n_along=30)
    v = rotate_x(v0, tilt)  # the top tilts away: the bottom opening faces the camera
    img = render_sketch(v, f, CFG)
    to_px = pixel_transform(v, f)
    px = dark(img)
    th = np.linspace(-np.pi, np.pi, 721)
    central = np.abs(np.cos(th)) < 0.7

    def rim(z):
        p = np.stack([radius * np.cos(th), radius * np.sin(th), np.full_like(th, z)], axis=1)
        q = rotate_x(p, tilt)
        return to_px(q[:, [0, 2]])

    top, bottom = rim(0.0), rim(-height)
    near_half = np.sin(th) < 0
    far_top = top[central & ~near_half]
    # The far half of the top rim lies behind the tube's front wall: no ink there.
    assert not np.any(near(far_top, px, 1.5))
    # The near half of the top rim is drawn, and the whole bottom rim, whose far
    # half is the inside of the tube seen through the opening.
    assert np.mean(near(top[central & near_half], px, 1.5)) > 0.98
    assert np.mean(near(bottom[central], px, 1.5)) > 0.98


def test_two_sided_orientation_does_not_matter():
    v, f = skirt(seed=1)
    a = render_sketch(v, f, CFG)
    b = render_sketch(v, f[:, ::-1].copy(), CFG)
    assert np.abs(a - b).max() < 1e-6


@pytest.mark.parametrize("scale", [0.01, 7.5])
def test_scaling_and_moving_a_mesh_does_not_change_its_sketch(scale):
    v, f = skirt(seed=2)
    a = render_sketch(v, f, CFG)
    b = render_sketch(v * scale + np.array([3.0, -2.0, 1.0]), f, CFG)
    assert np.mean(np.abs(a - b)) < 1e-3
    assert np.mean(np.abs(a - b) > 0.25) < 1e-3


def test_same_seed_same_augmented_sketch():
    v, f = skirt(seed=3)
    a = render_sketch(v, f, CFG, augment_seed=11)
    b = render_sketch(v, f, CFG, augment_seed=11)
    c = render_sketch(v, f, CFG, augment_seed=12)
    plain = render_sketch(v, f, CFG)
    assert np.array_equal(a, b)
    assert np.abs(a - c).mean() > 1e-3
    assert np.abs(a - plain).mean() > 1e-3
    for img in (a, c):
        assert img.shape == (224, 224) and img.min() < 0.5 and 0.0 <= img.min() and img.max() <= 1.0


def test_framing_keeps_proportions_long_and_short_skirts_differ():
    long_v, long_f = skirt(length=0.9, hem=0.32, seed=0)
    short_v, short_f = skirt(length=0.35, hem=0.22, seed=0)
    a, b = render_sketch(long_v, long_f, CFG), render_sketch(short_v, short_f, CFG)

    def box(img):
        p = dark(img)
        return p.min(axis=0), p.max(axis=0)

    (alo, ahi), (blo, bhi) = box(a), box(b)
    aspect_a = (ahi[1] - alo[1]) / (ahi[0] - alo[0])
    aspect_b = (bhi[1] - blo[1]) / (bhi[0] - blo[0])
    assert aspect_a > 1.5 * aspect_b
    # Both obey the rule: bbox diagonal = fill * size (+ line width), centred.
    for lo, hi in ((alo, ahi), (blo, bhi)):
        assert np.hypot(*(hi - lo)) == pytest.approx(CFG.fill * CFG.size, abs=CFG.line_width + 1.5)
        assert np.allclose(0.5 * (lo + hi), CFG.size / 2, atol=1.5)
    assert hog_distance(a, b) > 1.0


def test_config_size_and_line_width():
    v, f = sphere(1.0, 24)
    thin = render_sketch(v, f, SketchConfig(size=128, line_width=1.0, framing="fit"))
    thick = render_sketch(v, f, SketchConfig(size=128, line_width=4.0, framing="fit"))
    assert thin.shape == (128, 128)
    ratio = (1 - thick).sum() / (1 - thin).sum()
    assert 3.0 < ratio < 5.0
    with pytest.raises(GarmentError):
        SketchConfig(size=4)


def test_config_round_trips_through_json():
    import json

    cfg = SketchConfig(size=160, line_width=1.5)
    back = SketchConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back == cfg
    with pytest.raises(GarmentError):
        SketchConfig.from_dict({"size": 224, "colour": "red"})


def test_hog_descriptor():
    v, f = sphere(1.0, 24)
    img = render_sketch(v, f, CFG)
    d = hog_descriptor(img)
    assert d.shape == (6084,) and d.dtype == np.float32
    assert hog_distance(img, img) == 0.0
    assert hog_distance(d, hog_descriptor(render_sketch(*torus(), CFG))) > 0.5
    with pytest.raises(GarmentError):
        hog_descriptor(np.zeros((10, 10, 3)))


@pytest.mark.parametrize(
    "verts,faces",
    [
        (np.zeros((0, 3)), np.zeros((0, 3), int)),
        (np.array([[0, 0, 0], [1, 0, 0], [0, 0, np.nan]]), np.array([[0, 1, 2]])),
        (np.eye(3), np.array([[0, 1, 3]])),
        (np.eye(3), np.array([[0, 1]])),
    ],
)
def test_bad_meshes_raise_mesh_error(verts, faces):
    with pytest.raises(MeshError):
        render_sketch(verts, faces, CFG)


def test_inside_seen_through_an_opening_has_its_fold_lines():
    radius, k, amp, phase = 0.2, 10, 0.025, -np.pi / 2
    v0, f = fold_cylinder(k=k, radius=radius, amplitude=amp, phase=phase, n_along=30)
    v = rotate_x(v0, -30.0)  # the top tilts towards the camera: we look into the tube
    # Inflections of the back wall's cross-section (theta in (0, pi)); tilting
    # about x keeps their x. Seen from inside, they are its fold lines.
    th = np.linspace(1e-3, np.pi - 1e-3, 100001)
    r = radius + amp * np.cos(k * (th - phase))
    dr = -amp * k * np.sin(k * (th - phase))
    ddr = -amp * k * k * np.cos(k * (th - phase))
    kappa = r * r + 2 * dr * dr - r * ddr
    zc = np.flatnonzero(np.sign(kappa[1:]) != np.sign(kappa[:-1]))
    inflection_x = (r * np.cos(th))[zc]
    s30 = np.sin(np.deg2rad(30.0))
    length, xs = 0.0, []
    for st in extract_strokes(v, f):
        x, z = st.points[:, 0], st.points[:, 1]
        half = np.sqrt(np.clip(radius**2 - x**2, 0.0, None))
        # Between the near (lower) and far (upper) halves of the top rim, |x| < R/2:
        # only the inner surface of the back wall is seen there.
        within = (np.abs(x) < 0.5 * radius) & (z > -s30 * half + 0.04) & (z < s30 * half - 0.04)
        if st.kind == "suggestive" and within.sum() > 1:
            length += float(np.linalg.norm(np.diff(st.points[within], axis=0), axis=1).sum())
            xs.append(np.median(x[within]))
    # The fold lines of the inner wall are drawn (a one-sided renderer, whose
    # radial curvature has the wrong sign there, draws almost none)...
    assert len(xs) >= 4 and length > 0.3
    # ...at the inflections of the inner wall.
    assert np.all(np.min(np.abs(np.array(xs)[:, None] - inflection_x[None, :]), axis=1) < 0.006)


def test_a_draped_skirt_reads_as_silhouette_hem_and_vertical_folds():
    from pathlib import Path

    data = np.load(Path(__file__).parent / "data" / "sketch" / "pbd_skirt.npz")
    v, f = data["verts"].astype(np.float64), data["faces"].astype(np.int64)
    strokes = extract_strokes(v, f)
    kinds = {k: [st for st in strokes if st.kind == k] for k in ("contour", "suggestive", "boundary")}
    assert all(kinds.values())
    z_top, z_bottom = v[:, 2].max(), v[:, 2].min()
    height = z_top - z_bottom
    # Fold lines: several long, mostly vertical suggestive strokes below the hips.
    folds = [
        st
        for st in kinds["suggestive"]
        if np.ptp(st.points[:, 1]) > 0.15 * height
        and np.ptp(st.points[:, 1]) > 2.0 * np.ptp(st.points[:, 0])
        and np.median(st.points[:, 1]) < z_top - 0.3 * height
    ]
    assert len(folds) >= 4
    # The silhouette spans the garment's height on both sides.
    left = min(st.points[:, 0].min() for st in kinds["contour"])
    right = max(st.points[:, 0].max() for st in kinds["contour"])
    assert left < v[:, 0].min() + 0.01 and right > v[:, 0].max() - 0.01
    img = render_sketch(v, f, CFG)
    ink = (img < 0.5).mean()
    assert 0.02 < ink < 0.12  # a line drawing, not a filled shape or an empty page


def test_seams_repeated_for_uvs_are_welded_not_drawn():
    n_around, n_along = 96, 30
    v, f = skirt(seed=7, n_around=n_around, n_along=n_along)
    # Split the tube along grid column c (in front, near x = 0.3 R): faces of
    # column c get their own copies of its vertices, as an OBJ with UVs stores
    # a seam. Face k of each half of the grid belongs to column k // (n_along - 1).
    c = n_around * 3 // 4 + 5
    column = (np.arange(len(f)) % (n_around * (n_along - 1))) // (n_along - 1)
    seam = np.arange(c * n_along, (c + 1) * n_along)
    remap = np.arange(len(v))
    remap[seam] = len(v) + np.arange(n_along)
    v2 = np.concatenate([v, v[seam]])
    f2 = np.where((column == c)[:, None], remap[f], f)
    assert np.sum(np.isin(f2, remap[seam])) > 0 and np.sum(np.isin(f2, seam)) > 0
    a = render_sketch(v, f, CFG)
    b = render_sketch(v2, f2, CFG)
    assert np.mean(np.abs(a - b)) < 1e-3
    unwelded = render_sketch(v2, f2, SketchConfig(weld_tolerance=0.0, framing="fit"))
    assert np.mean(np.abs(a - unwelded)) > 2e-3  # the seam would be drawn
