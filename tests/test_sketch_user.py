"""Normalising hand-drawn sketches: same framing, line width and contrast as rendered ones."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image, ImageDraw

from garment_ops.sketch import (
    SketchConfig,
    SketchImageError,
    extract_strokes,
    frame_strokes,
    normalize_user_sketch,
    render_sketch,
)
from garment_ops.sketch.shapes import skirt

CFG = SketchConfig(framing="fit")  # drawings of any size and place: the fit rule (body framing: test_sketch_framing)


@pytest.fixture(scope="module")
def rendered():
    v, f = skirt(seed=4)
    strokes = frame_strokes(extract_strokes(v, f, CFG), CFG)
    return render_sketch(v, f, CFG), strokes


def hand_drawn(strokes, canvas, scale, offset, width, ink, background, mode="RGB", jpeg=None, jitter=0.0, seed=0):
    """Redraw framed strokes with PIL like a person would: another size, pen and paper."""
    rng = np.random.default_rng(seed)
    im = Image.new(mode, canvas, background)
    d = ImageDraw.Draw(im)
    for st in strokes:
        p = st.points * scale + np.asarray(offset)
        if jitter:
            p = p + rng.normal(0, jitter, size=2)  # each stroke slightly displaced
        d.line([tuple(q) for q in p.tolist()], fill=ink, width=width, joint="curve")
    if jpeg:
        buf = io.BytesIO()
        im.convert("RGB").save(buf, format="JPEG", quality=jpeg)
        buf.seek(0)
        im = Image.open(buf)
    return im


def stats(img):
    """Line width (ink per skeleton length), ink bounding box and ink mass."""
    from skimage.morphology import skeletonize

    mask = img < 0.5
    skel = skeletonize(mask)
    r, c = np.nonzero(mask)
    return {
        "width": float((1.0 - img).sum() / skel.sum()),
        "box": np.array([c.min(), c.max(), r.min(), r.max()], float),
        "mass": float((1.0 - img).sum()),
    }


def chamfer(a, b):
    from scipy.spatial import cKDTree

    pa = np.argwhere(a < 0.5)
    pb = np.argwhere(b < 0.5)
    return float(np.mean(cKDTree(pb).query(pa)[0])), float(np.mean(cKDTree(pa).query(pb)[0]))


STYLES = {
    "thick blue pen on beige paper, JPEG": dict(
        canvas=(900, 800), scale=3.3, offset=(80, 20), width=11, ink=(20, 40, 160), background=(240, 230, 200), jpeg=60
    ),
    "thin black on transparent RGBA": dict(
        canvas=(300, 260), scale=1.1, offset=(5, 5), width=1, ink=(0, 0, 0, 255), background=(0, 0, 0, 0), mode="RGBA"
    ),
    "grey pencil, large scan": dict(
        canvas=(2100, 1700), scale=7.0, offset=(300, 60), width=5, ink=(90, 90, 90), background=(252, 252, 250), jitter=1.5
    ),
    "white chalk on a dark board": dict(
        canvas=(500, 500), scale=2.0, offset=(30, 20), width=6, ink=(235, 235, 235), background=(30, 45, 35)
    ),
    "small greyscale PNG": dict(canvas=(120, 120), scale=0.5, offset=(4, 4), width=2, ink=0, background=255, mode="L"),
}


@pytest.mark.parametrize("style", list(STYLES))
def test_normalised_hand_drawing_matches_rendered_sketch(rendered, style):
    ref, strokes = rendered
    img = normalize_user_sketch(hand_drawn(strokes, **STYLES[style]), CFG)
    assert img.shape == (CFG.size, CFG.size) and img.dtype == np.float32
    assert img.min() < 0.05 and img.max() == pytest.approx(1.0)  # same contrast
    s_ref, s_img = stats(ref), stats(img)
    assert s_img["width"] == pytest.approx(s_ref["width"], rel=0.15)
    assert np.all(np.abs(s_img["box"] - s_ref["box"]) <= 3.0)
    a, b = chamfer(img, ref)
    assert a < 1.5 and b < 1.5
    assert s_img["mass"] == pytest.approx(s_ref["mass"], rel=0.2)


def test_normalise_accepts_paths_and_arrays(rendered, tmp_path):
    ref, strokes = rendered
    im = hand_drawn(strokes, **STYLES["thick blue pen on beige paper, JPEG"])
    p = tmp_path / "drawing.jpg"
    im.convert("RGB").save(p, quality=80)
    a = normalize_user_sketch(p, CFG)
    b = normalize_user_sketch(np.asarray(im.convert("RGB")), CFG)
    assert np.abs(a - b).mean() < 0.01
    # Normalising a rendered sketch gives it back (it is already normalised).
    c = normalize_user_sketch(ref, CFG)
    assert chamfer(c, ref)[0] < 1.0


def test_empty_image_is_rejected():
    with pytest.raises(SketchImageError, match="no strokes"):
        normalize_user_sketch(Image.new("RGB", (300, 200), (255, 255, 255)))
    with pytest.raises(SketchImageError, match="no strokes"):
        normalize_user_sketch(Image.new("RGBA", (300, 200), (0, 0, 0, 0)))


@pytest.mark.parametrize("kind", ["uniform noise", "smooth photo"])
def test_photo_like_images_are_rejected(kind):
    rng = np.random.default_rng(0)
    if kind == "uniform noise":
        a = rng.integers(0, 256, size=(240, 320, 3), dtype=np.uint8)
    else:
        yy, xx = np.mgrid[0:240, 0:320]
        base = 128 + 80 * np.sin(xx / 23.0) * np.cos(yy / 31.0)
        a = np.clip(base[..., None] + rng.normal(0, 12, size=(240, 320, 3)), 0, 255).astype(np.uint8)
    with pytest.raises(SketchImageError, match="photo"):
        normalize_user_sketch(a)


def test_a_file_that_is_not_an_image_is_rejected(tmp_path):
    p = tmp_path / "notes.png"
    p.write_text("this is not a picture\n")
    with pytest.raises(SketchImageError, match="not a readable image"):
        normalize_user_sketch(p)
    with pytest.raises(SketchImageError, match="no such file"):
        normalize_user_sketch(tmp_path / "missing.png")


def test_unevenly_lit_photographed_page(rendered):
    ref, strokes = rendered
    im = hand_drawn(strokes, canvas=(800, 700), scale=3.0, offset=(60, 30), width=6, ink=(30, 30, 30), background=(255, 255, 255))
    a = np.asarray(im, dtype=np.float64)
    yy, xx = np.mgrid[0 : a.shape[0], 0 : a.shape[1]]
    light = 0.35 + 0.65 * (xx / a.shape[1]) * (0.8 + 0.2 * yy / a.shape[0])  # a shadow across the page
    paper = np.array([250.0, 240.0, 215.0])
    photo = np.where(a < 128, a, paper) * light[..., None]
    photo += np.random.default_rng(0).normal(0, 3, photo.shape)
    img = normalize_user_sketch(np.clip(photo, 0, 255).astype(np.uint8), CFG)
    s_ref, s_img = stats(ref), stats(img)
    assert s_img["width"] == pytest.approx(s_ref["width"], rel=0.15)
    assert np.all(np.abs(s_img["box"] - s_ref["box"]) <= 3.0)
    assert max(chamfer(img, ref)) < 1.5


def test_a_photo_of_a_filled_object_is_rejected():
    yy, xx = np.mgrid[0:400, 0:600]
    blob = ((xx - 300) / 120.0) ** 2 + ((yy - 200) / 70.0) ** 2 < 1.0
    shade = 40 + 60 * (xx / 600.0)
    a = np.where(blob, shade, 250.0)
    a = np.repeat(a[..., None], 3, axis=2) + np.random.default_rng(0).normal(0, 2, (400, 600, 3))
    with pytest.raises(SketchImageError, match="filled shape or a photo"):
        normalize_user_sketch(np.clip(a, 0, 255).astype(np.uint8))


def test_a_very_large_scan_with_thin_lines(rendered):
    ref, strokes = rendered
    im = hand_drawn(strokes, canvas=(5000, 4200), scale=18.0, offset=(500, 300), width=4, ink=(0, 0, 0), background=(255, 255, 255))
    img = normalize_user_sketch(im, CFG)
    assert np.all(np.abs(stats(img)["box"] - stats(ref)["box"]) <= 3.0)
    assert max(chamfer(img, ref)) < 1.5


def _drift(out: np.ndarray, ref: np.ndarray) -> tuple[float, float, float, float]:
    """How far a normalised sketch ``out`` is from ``ref`` (both (S, S), white = 1): the
    fraction of pixels that differ, the largest difference, the change of the total ink
    (relative) and of the HOG descriptor (the model's input; L2, relative)."""
    from garment_ops.learn.features import hog_features

    d = np.abs(out - ref)
    h = hog_features(np.stack([ref, out]))
    ink = abs(float((1 - out).sum()) / float((1 - ref).sum()) - 1)
    return float(np.mean(d > 0)), float(d.max()), ink, float(np.linalg.norm(h[1] - h[0]) / np.linalg.norm(h[0]))


DRIFT = (0.005, 64 / 255, 0.01, 0.15)
"""The stated tolerance of the normalisation against PIL's own drawing of round joints (as
it was until the joints were stamped in one numpy pass): at most 0.5 % of the pixels
differ, none by more than 64/255 (4 of a pixel's 16 supersampled pixels), the total ink
within 1 %, the HOG within 15 % (relative L2). Measured on the 13 drawings below: 0.24 %,
48/255, 0.55 %, 8 %; on 16 real skirts and 16 shirts the served models' answers moved by
0.7 mm (median of the mean vertex distance; 1.6 mm at most, 4.7 mm the farthest vertex),
against ~70 mm between two neighbouring sketches (benchmarks/bench_sketch_query.py)."""


def test_normalisation_gives_what_it_gave_before_it_was_vectorised():
    """13 drawings: the five pen-and-paper styles above, the photographed page, and real
    drapes of a re-sketched store drawn at 512 px as the UI's canvas sends them (grey PNG,
    opaque RGBA, strokes on a transparent canvas; canvas scale and fit). Their outputs
    from before the vectorisation (main 08598e2, tests/data/sketch/make_normalize_golden.py,
    PIL's pie-slice joints) are met within :data:`DRIFT`; the drift is not nothing (the
    joints are PIL's disks now) and a drawing that changed is caught."""
    import json
    from pathlib import Path

    from garment_ops.sketch.io import open_image_bytes

    z = np.load(Path(__file__).parent / "data" / "sketch" / "normalize_golden.npz")
    meta = json.loads(str(z["meta"]))
    assert len(meta) == 13
    for i, m in enumerate(meta):
        kw = m["kwargs"]
        out = normalize_user_sketch(open_image_bytes(z[f"input_{i}"].tobytes()), SketchConfig(**kw.get("config", {})),
                                    max_side=kw.get("max_side", 2048), fit=kw.get("fit", False))
        ref = z[f"output_{i}"].astype(np.float32) / 255
        assert ref.min() < 0.5 and out.shape == ref.shape, m["name"]  # a drawing, not a blank page
        drift = _drift(out, ref)
        assert all(x <= tol for x, tol in zip(drift, DRIFT)), (m["name"], drift)
        if i == 0:  # the check can fail: one stroke pixel less is beyond it
            r, c = np.argwhere(out < 0.5)[len(np.argwhere(out < 0.5)) // 2]
            worse = out.copy()
            worse[r - 2 : r + 3, c - 2 : c + 3] = 1.0
            assert not all(x <= tol for x, tol in zip(_drift(worse, ref), DRIFT))


def test_stamped_joints_draw_what_pil_draws_within_the_tolerance(rendered):
    """draw_polylines (the normalisation's drawer) against draw_strokes (PIL's round joints,
    the renderer's drawer) on the same strokes: a drape's, the five styles' skeletons; the
    segments and end caps are PIL's own, only the joints differ."""
    from garment_ops.sketch.strokes import draw_polylines, draw_strokes
    from garment_ops.sketch.user import canvas_strokes, ink_map, skeleton_strokes

    sets = [rendered[1]]
    for style in STYLES.values():
        strength = ink_map(hand_drawn(sets[0], **style))
        sets.append(canvas_strokes(skeleton_strokes(strength > 0.3), strength.shape, 1, CFG))
    for strokes in sets:
        ref, out = draw_strokes(strokes, CFG), draw_polylines(strokes, CFG)
        drift = _drift(out, ref)
        assert all(x <= tol for x, tol in zip(drift, DRIFT)), drift
        assert drift[0] > 0  # the joints are not PIL's: a drift to bound, not zero


def test_all_strokes_smoothed_at_once_equal_scipy_one_by_one():
    from scipy.ndimage import gaussian_filter1d

    from garment_ops.sketch.user import smooth_polylines

    rng = np.random.default_rng(5)
    lines = [np.cumsum(rng.normal(0, 1.5, (int(n), 2)), axis=0) for n in rng.integers(1, 40, 60)]
    closed = [bool(c) for c in rng.integers(0, 2, 60)]
    for sigma in (0.7, 1.0, 2.0):
        got = smooth_polylines(lines, closed, sigma, min_points=5)
        for q, c, g in zip(lines, closed, got):
            want = q if len(q) < 5 else gaussian_filter1d(q, sigma, axis=0, mode="wrap" if c else "nearest")
            assert np.array_equal(g, want)


def test_grey_png_bytes_is_a_lossless_png_of_pils_size(rendered):
    """The service's answer PNG (our own encoder): PIL decodes it to the same pixels, a
    sketch's file is no larger than PIL's at the service's former compress_level 1 (+10 %),
    a noisy image too; a colour or float array is one clear error."""
    from garment_ops.errors import GarmentError
    from garment_ops.sketch.io import grey_png_bytes, to_uint8

    noisy = np.random.default_rng(0).integers(0, 256, (37, 53), dtype=np.uint8)
    for img in (to_uint8(rendered[0]), noisy):
        data = grey_png_bytes(img)
        back = Image.open(io.BytesIO(data))
        assert back.mode == "L" and np.array_equal(np.asarray(back), img)
        buf = io.BytesIO()
        Image.fromarray(img).save(buf, format="PNG", compress_level=1)
        assert len(data) <= 1.1 * len(buf.getvalue())
    for bad in (np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4)), np.zeros((0, 4), np.uint8)):
        with pytest.raises(GarmentError, match="greyscale PNG"):
            grey_png_bytes(bad)


def test_no_ink_square_means_no_pixel_that_deep_in_the_ink():
    """The line-drawing check skips the distance transform when no square of ink of side
    2 floor(r / sqrt 2) + 1 exists: then no pixel is farther than r from the background."""
    from scipy.ndimage import binary_dilation, distance_transform_edt

    from garment_ops.sketch.user import _has_ink_square

    rng = np.random.default_rng(2)
    for k in range(40):
        ink = binary_dilation(rng.random((60, 70)) < 0.02, iterations=int(rng.integers(0, 6)))
        ink[0], ink[-1], ink[:, 0], ink[:, -1] = False, False, False, False
        deepest = float(distance_transform_edt(ink).max())
        for r in (1.0, 2.5, 4.0, 7.0):
            if not _has_ink_square(ink, 2 * int(r / np.sqrt(2)) + 1):
                assert deepest <= r
        assert _has_ink_square(ink, 2 * int(deepest / np.sqrt(2) - 1e-9) + 1) or deepest < np.sqrt(2)
