"""The numpy HOG (garment_ops.sketch.hog) equals scikit-image's, on real and made-up sketches."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from garment_ops.errors import GarmentError
from garment_ops.learn.features import hog_features
from garment_ops.sketch.hog import hog_descriptor, hog_descriptor_skimage, hog_descriptors

pytest.importorskip("skimage")

TOL = 1e-5
"""Largest allowed |ours - scikit-image's| over every descriptor entry (issue 21)."""

STORE = Path(__file__).resolve().parents[2] / "shared" / "datasets" / "train-v2.zarr"  # ../shared beside the repo
PER_TYPE = 100
"""Real sketches per garment type: the first ok drapes, cycling clean / augmented views."""


def reference(imgs, **kw) -> np.ndarray:
    return np.stack([hog_descriptor_skimage(im, **kw) for im in imgs])


def max_diff(imgs, **kw) -> float:
    return float(np.abs(hog_descriptors(np.asarray(imgs), **kw) - reference(imgs, **kw)).max())


@pytest.fixture(scope="module")
def real_sketches() -> np.ndarray:
    """(300, 224, 224) uint8 sketches of train-v2.zarr: 100 ok drapes per type,
    view i % 3 of the i-th (0 clean, 1 and 2 augmented)."""
    if not STORE.exists():
        pytest.skip(f"no prebuilt store at {STORE} (the shared datasets sit in ../shared beside the repo)")
    from garment_ops.dataset.store import open_root

    root = open_root(str(STORE), "r")
    out = []
    for t in ("shirt", "skirt", "kimono"):
        grp = root[t]
        ok = np.flatnonzero(grp["status"][:] == 1)[:PER_TYPE]
        sk = grp["sketches"]
        out += [sk[int(j), i % sk.shape[1]] for i, j in enumerate(ok)]
    return np.stack(out)


def test_equals_skimage_on_real_sketches(real_sketches):
    assert real_sketches.shape == (300, 224, 224) and real_sketches.dtype == np.uint8
    ours = hog_descriptors(real_sketches)
    ref = reference(real_sketches)
    assert ours.shape == ref.shape == (300, 6084) and ours.dtype == np.float32
    d = np.abs(ours - ref)
    assert d.max() <= TOL, f"max |numpy - skimage| {d.max():.3g} on sketch {int(d.max(1).argmax())}"
    # what the model sees: hog_features of the float sketches, all at once and one by one
    assert np.abs(hog_features(real_sketches[:20]) - ref[:20]).max() <= TOL
    assert np.array_equal(hog_features(real_sketches[:20]), np.stack([hog_descriptor(s) for s in real_sketches[:20]]))


def _line(shape, p0, p1, width=1.5) -> np.ndarray:
    """(h, w) float64, white paper with one dark line from p0 to p1 (row, col, px),
    grey within ``width`` px of it (an anti-aliased pen)."""
    q = np.stack(np.mgrid[: shape[0], : shape[1]], axis=-1).astype(float)
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    t = np.clip(((q - a) @ (b - a)) / max(float((b - a) @ (b - a)), 1e-12), 0.0, 1.0)
    d = np.linalg.norm(q - (a + t[..., None] * (b - a)), axis=-1)
    return np.clip(d / width, 0.0, 1.0)


def _strokes(shape, seed, k=12) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = np.ones(shape)
    for _ in range(k):
        p0, p1 = rng.uniform(0, shape, 2), rng.uniform(0, shape, 2)
        img = np.minimum(img, _line(shape, p0, p1, width=rng.uniform(0.8, 3.0)))
    return img


@pytest.mark.parametrize("name,img", [
    ("blank", np.ones((224, 224))),
    ("black", np.zeros((224, 224))),
    ("horizontal line", _line((224, 224), (100, 10), (100, 210))),
    ("vertical line on a cell edge", _line((224, 224), (5, 32), (220, 32), width=1.0)),
    ("diagonal line", _line((224, 224), (0, 0), (223, 223))),
    ("hard step", np.where(np.arange(224)[None, :] < 101, 0.0, 1.0) * np.ones((224, 1))),
    ("strokes", _strokes((224, 224), 0)),
    ("strokes, uint8", (255 * _strokes((224, 224), 1)).astype(np.uint8)),
    ("strokes, float32", _strokes((224, 224), 2).astype(np.float32)),
    ("noise", np.random.default_rng(3).random((224, 224))),
    ("faint noise", 1.0 - 1e-4 * np.random.default_rng(4).random((224, 224))),
    ("200 x 187, not a multiple of 16", _strokes((200, 187), 5)),
    ("32 x 300, one block high", _strokes((32, 300), 6)),
    ("47 x 33", _strokes((47, 33), 7)),
], ids=lambda x: x if isinstance(x, str) else "")
def test_equals_skimage_on_made_up_sketches(name, img):
    ours = hog_descriptor(img)
    ref = hog_descriptor_skimage(img)
    assert ours.shape == ref.shape and ours.dtype == np.float32
    assert np.abs(ours - ref).max() <= TOL, name


@pytest.mark.parametrize("kw", [
    {"orientations": 8, "cell_px": 7, "block_cells": 3},
    {"orientations": 7, "cell_px": 5, "block_cells": 2},
    {"orientations": 12, "cell_px": 8, "block_cells": 1},
    {"orientations": 9, "cell_px": 1, "block_cells": 2},
])
def test_equals_skimage_with_other_settings(kw):
    imgs = [_strokes((61, 50), 8), np.random.default_rng(9).random((61, 50))]
    assert max_diff(imgs, **kw) <= TOL


def test_a_blank_sketch_has_a_zero_descriptor_and_a_stack_is_its_sketches():
    assert not hog_descriptor(np.full((224, 224), 255, np.uint8)).any()
    imgs = np.stack([_strokes((96, 80), s) for s in range(3)])
    assert np.array_equal(hog_descriptors(imgs), np.stack([hog_descriptor(im) for im in imgs]))
    assert hog_descriptors(np.ones((0, 224, 224))).shape == (0, 6084)


@pytest.mark.parametrize("bad", [
    np.ones((31, 224)),                         # under one 2 x 2 block of 16 px cells
    np.ones((224, 224, 3)),                     # colour
    np.full((224, 224), np.nan),
])
def test_bad_sketches_are_refused(bad):
    with pytest.raises(GarmentError):
        hog_descriptor(bad)
