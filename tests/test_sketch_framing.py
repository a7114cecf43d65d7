"""The body framing: sketches keep the absolute size and position of what they draw.

A drape's sketch is a fixed window of the body's frame (SketchConfig.window), and a
designer's drawing is read at its canvas's scale, so a garment 20 % larger is drawn
20 % larger, a garment 10 cm higher is drawn 14 px higher (140 px/m), and a drawing
on the canvas comes out where the rendered sketch of the same garment does.
"""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageDraw

from garment_ops.errors import GarmentError
from garment_ops.sketch import (
    SketchConfig,
    check_framing,
    extract_strokes,
    frame_strokes,
    identity_of_store,
    normalize_user_sketch,
    render_sketch,
    sketch_config_of,
    sketch_identity,
    window_transform,
)
from garment_ops.sketch.shapes import skirt

CFG = SketchConfig()


def on_body(v: np.ndarray, waist_z: float = 1.0) -> np.ndarray:
    """The analytic skirt (waist at z = 0, hanging down) with its waist at ``waist_z`` m."""
    return v + np.array([0.0, 0.0, waist_z])


def ink_box(img: np.ndarray) -> np.ndarray:
    """[col min, col max, row min, row max] of the dark pixels."""
    r, c = np.nonzero(img < 0.5)
    return np.array([c.min(), c.max(), r.min(), r.max()], dtype=float)


def test_the_window_is_a_fixed_scale_and_origin():
    s, t = window_transform(CFG)
    assert s == pytest.approx(224 / 1.6)  # 140 px per metre
    # The window's centre (x 0, z 0.8 m) is the image centre; z = 0 (the floor) the bottom edge.
    assert np.allclose(np.array([0.0, -0.8]) * s + t, [112, 112])
    assert np.allclose(np.array([-0.8, -0.0]) * s + t, [0, 224])


@pytest.mark.parametrize("waist_z", [0.9, 1.05])
def test_a_garment_20_percent_larger_gives_ink_20_percent_larger(waist_z):
    v, f = skirt(length=0.55, hem=0.3, seed=1)
    v = on_body(v, waist_z)
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    big = (v - centre) * 1.2 + centre
    a, b = ink_box(render_sketch(v, f)), ink_box(render_sketch(big, f))
    wa, ha = a[1] - a[0], a[3] - a[2]
    wb, hb = b[1] - b[0], b[3] - b[2]
    # Ink extents grow with the garment (line width, ~2 px, does not).
    assert (hb - 2) / (ha - 2) == pytest.approx(1.2, abs=0.03)
    assert (wb - 2) / (wa - 2) == pytest.approx(1.2, abs=0.03)
    # And in absolute terms: the drawn height is the garment's height at 140 px/m.
    assert ha == pytest.approx((v[:, 2].max() - v[:, 2].min()) * 140, abs=3)


def test_position_is_kept():
    v, f = skirt(length=0.5, seed=2)
    low, high = render_sketch(on_body(v, 0.9), f), render_sketch(on_body(v, 1.0), f)
    d = ink_box(low) - ink_box(high)
    assert np.allclose(d[2:], 14.0, atol=1.0)  # 10 cm higher = 14 px up
    assert np.allclose(d[:2], 0.0, atol=1.0)


def test_the_fit_rule_drops_the_size_that_the_body_framing_keeps():
    v, f = skirt(length=0.55, seed=1)
    v = on_body(v)
    fit = SketchConfig(framing="fit")
    a, b = render_sketch(v, f, fit), render_sketch(v * 1.2, f, fit)
    assert np.abs(ink_box(a) - ink_box(b)).max() <= 1.0


def test_augmentation_moves_and_scales_a_little_and_reproducibly():
    v, f = skirt(length=0.6, seed=3)
    v = on_body(v)
    plain = ink_box(render_sketch(v, f))
    h0 = plain[3] - plain[2]
    shifts, scales = [], []
    for seed in range(8):
        img = render_sketch(v, f, augment_seed=seed)
        assert np.array_equal(img, render_sketch(v, f, augment_seed=seed))
        b = ink_box(img)
        scales.append((b[3] - b[2]) / h0)
        shifts.append(0.5 * (b[2] + b[3]) - 0.5 * (plain[2] + plain[3]))
    scales, shifts = np.array(scales), np.array(shifts)
    a = CFG.augment
    # Within the hand's ranges (plus a few px of stroke changes at the ends) ...
    assert np.all(np.abs(np.log(scales)) < a.scale_jitter + 0.06)
    assert np.all(np.abs(shifts) < a.shift_px + 0.5 * h0 * (np.exp(a.scale_jitter) - 1) + 4)
    # ... and not nothing: the sketches do move.
    assert np.ptp(shifts) > 1.0


def draw_on_canvas(strokes_px, side: int, width: int) -> Image.Image:
    """A designer's drawing on a ``side`` px canvas that shows the body window."""
    im = Image.new("RGB", (side, side), (255, 255, 255))
    d = ImageDraw.Draw(im)
    k = side / CFG.size
    for st in strokes_px:
        d.line([tuple(q) for q in (st.points * k).tolist()], fill=(10, 10, 10), width=width, joint="curve")
    return im


@pytest.mark.parametrize("side, width", [(512, 5), (224, 2), (1000, 9)])
def test_a_drawing_on_the_canvas_lands_where_the_rendered_sketch_does(side, width):
    v, f = skirt(length=0.6, hem=0.33, seed=4)
    v = on_body(v, 0.95)
    ref = render_sketch(v, f)
    strokes = frame_strokes(extract_strokes(v, f, CFG), CFG)
    img = normalize_user_sketch(draw_on_canvas(strokes, side, width), CFG)
    assert np.abs(ink_box(img) - ink_box(ref)).max() <= 3.0
    from scipy.spatial import cKDTree

    pa, pb = np.argwhere(img < 0.5), np.argwhere(ref < 0.5)
    assert np.mean(cKDTree(pb).query(pa)[0]) < 1.5 and np.mean(cKDTree(pa).query(pb)[0]) < 1.5
    # "fit" frames the same drawing scale-free: centred and larger than on the mannequin.
    fitted = ink_box(normalize_user_sketch(draw_on_canvas(strokes, side, width), CFG, fit=True))
    assert np.hypot(fitted[1] - fitted[0], fitted[3] - fitted[2]) == pytest.approx(CFG.fill * CFG.size, abs=4)
    assert 0.5 * (fitted[2] + fitted[3]) == pytest.approx(112, abs=2)


def test_a_non_square_canvas_is_centred_with_its_longer_side_across_the_window():
    im = Image.new("L", (400, 200), 255)
    ImageDraw.Draw(im).line([(0, 100), (399, 100)], fill=0, width=3)
    b = ink_box(normalize_user_sketch(im, CFG))
    assert b[0] <= 1 and b[1] >= 222  # the full width across the image
    assert 0.5 * (b[2] + b[3]) == pytest.approx(112, abs=1.5)


def test_identities_say_the_framing_and_a_mismatch_is_one_clear_line():
    body = sketch_identity(CFG)
    assert body["framing"] == {"rule": "body", "window": [0.0, 0.8, 1.6], "size": 224}
    assert sketch_config_of(body) == CFG
    old = identity_of_store({"sketches": {"count": 3, "size": 224}})  # a store from before identities
    assert old["framing"]["rule"] == "fit" and old["version"] == 1
    assert sketch_config_of(old).framing == "fit"
    check_framing(body, sketch_identity(SketchConfig()))
    with pytest.raises(GarmentError, match="resketch") as e:
        check_framing(old, body, "the store's sketches")
    assert "\n" not in str(e.value) and "fit framing" in str(e.value) and "body framing" in str(e.value)
    other = sketch_identity(SketchConfig(window=(0.0, 0.9, 1.8)))
    with pytest.raises(GarmentError, match="1.8 m a side"):
        check_framing(other, body)


def test_bad_framing_settings_are_refused():
    with pytest.raises(GarmentError, match="framing"):
        SketchConfig(framing="tight")
    with pytest.raises(GarmentError, match="window"):
        SketchConfig(window=(0.0, 0.8, 0.0))
    with pytest.raises(GarmentError, match="window"):
        SketchConfig(window=(0.0, float("nan"), 1.6))
