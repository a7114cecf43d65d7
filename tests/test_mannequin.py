"""The mannequin under the designers' canvas: a body's frontal silhouette in the sketch
window (garment_ops.sketch.silhouette), at the body framing's 140 px/m with the feet on
the window's bottom edge, so a stroke over the mannequin's hip lands where a rendered
sketch of a garment at that hip does."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageDraw
from scipy.ndimage import distance_transform_edt

from garment_ops.body import make_body
from garment_ops.sketch import SketchConfig, render_sketch, window_transform
from garment_ops.sketch.silhouette import silhouette_mask, silhouette_outline

CFG = SketchConfig()
SHORT = [-1.0] + [0.0] * 9  # 1.53 m: the whole body inside the 1.6 m window


def fill(polygons, size: int, scale: int = 1) -> np.ndarray:
    """Polygons (col, row px) filled with the even-odd rule at ``scale`` x ``size``."""
    im = Image.new("1", (size * scale, size * scale), 0)
    for p in polygons:
        layer = Image.new("1", im.size, 0)
        ImageDraw.Draw(layer).polygon([tuple(q) for q in (p * scale).tolist()], fill=1)
        im = Image.fromarray(np.asarray(im) ^ np.asarray(layer))
    return np.asarray(im)


def test_the_silhouette_is_at_140_px_per_metre_with_the_feet_on_the_window_bottom():
    body = make_body(SHORT)
    height = float(body.verts[:, 2].max())
    assert window_transform(CFG)[0] == pytest.approx(140.0)
    mask = silhouette_mask(body.verts, body.faces, CFG)
    assert mask.shape == (224, 224)
    rows = np.flatnonzero(mask.any(axis=1))
    assert rows.max() == 223  # the feet (z = 0) on the window's bottom edge
    assert abs((224 - rows.min()) - 140 * height) <= 2  # its height in px: height x 140 px/m
    cols = np.flatnonzero(mask.any(axis=0))  # centred on x = 0, the hands at their x
    assert abs(cols.min() - (112 + 140 * body.verts[:, 0].min())) <= 2
    assert abs(cols.max() + 1 - (112 + 140 * body.verts[:, 0].max())) <= 2
    outline = np.concatenate(silhouette_outline(body.verts, body.faces, CFG))
    assert outline[:, 1].max() == pytest.approx(224, abs=0.5)
    assert abs((224 - outline[:, 1].min()) - 140 * height) <= 2


def test_the_outline_filled_gives_the_mask_back_and_follows_the_body():
    for betas in (None, SHORT, [0.0, 1.0, -1.0, 0.5, 0, 0, 0, 0, 0, 0]):
        body = make_body(betas)
        polys = silhouette_outline(body.verts, body.faces, CFG)
        assert polys and all(p.shape[1] == 2 and np.allclose(p[0], p[-1]) for p in polys)
        assert sum(len(p) for p in polys) < 2000  # a few hundred points: small enough to send
        mask4 = silhouette_mask(body.verts, body.faces, CFG, scale=4)
        filled = fill(polys, CFG.size, 4)
        iou = (filled & mask4).sum() / (filled | mask4).sum()
        assert iou > 0.98, iou
    tall = make_body([1.0] + [0.0] * 9)  # 1.70 m: the head is clipped at the window's top
    assert silhouette_mask(tall.verts, tall.faces, CFG)[0].any()
    a = silhouette_mask(tall.verts, tall.faces, CFG)
    b = silhouette_mask(make_body(SHORT).verts, make_body(SHORT).faces, CFG)
    assert (a ^ b).sum() > 500  # another body, another mannequin


def test_a_rendered_sketch_of_the_body_traces_the_mannequin():
    """The occluding contour of the body's own rendered sketch runs along the silhouette's
    outline: what is drawn over the mannequin is where the renderer puts it."""
    body = make_body(SHORT)
    sk = render_sketch(body.verts, body.faces, CFG)
    ink = sk < 0.5
    dist = distance_transform_edt(~ink)
    outline = np.concatenate(silhouette_outline(body.verts, body.faces, CFG))
    inside = (outline[:, 1] < 223) & (outline[:, 1] > 1)  # the window's edge is no contour
    c = np.clip(outline[inside, 0].astype(int), 0, 223)
    r = np.clip(outline[inside, 1].astype(int), 0, 223)
    near = dist[r, c] <= 2.0
    assert near.mean() > 0.95, near.mean()


def test_nothing_in_the_window_gives_no_outline():
    body = make_body()
    far = body.verts + np.array([5.0, 0.0, 0.0], dtype=np.float32)
    assert not silhouette_mask(far, body.faces, CFG).any()
    assert silhouette_outline(far, body.faces, CFG) == []
