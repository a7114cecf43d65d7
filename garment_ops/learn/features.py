"""What the sketch encoder of :class:`~garment_ops.learn.model.GarmentModel` takes:
the fixed HOG descriptors (:func:`hog_features`) or the CNN's ink images (:func:`cnn_input`).

Sketches are (n, S, S) uint8 or float images, white = background. Pure numpy
(PIL to resample a sketch whose side is not a multiple of :data:`CNN_INPUT_PX`).
"""

from __future__ import annotations

import numpy as np

from garment_ops.errors import GarmentError

CNN_INPUT_PX = 112
"""The CNN sees the sketch area-averaged to this side (lines stay visible, 4x cheaper)."""


def sketch_float(img: np.ndarray) -> np.ndarray:
    """A sketch (..., S, S) as float32 in [0, 1], white = 1 (uint8 is divided by 255)."""
    a = np.asarray(img)
    if a.dtype == np.uint8:
        return a.astype(np.float32) / 255.0
    a = a.astype(np.float32)
    if not np.isfinite(a).all():
        raise GarmentError("the sketch contains NaN or infinite pixels")
    return np.clip(a, 0.0, 1.0)


def hog_features(sketches: np.ndarray) -> np.ndarray:
    """(n, S, S) sketches -> (n, 6084) float32 HOG descriptors (S = 224), all at once
    (:func:`garment_ops.sketch.hog.hog_descriptors`, ~1 ms a sketch)."""
    from garment_ops.sketch.hog import hog_descriptors

    imgs = sketch_float(sketches)
    return hog_descriptors(imgs.reshape(-1, *imgs.shape[-2:]))


def cnn_input(sketches: np.ndarray) -> np.ndarray:
    """(n, S, S) sketches -> (n, 1, 112, 112) float32 ink (1 = line, 0 = paper), area-averaged."""
    imgs = 1.0 - sketch_float(sketches).reshape(-1, *np.shape(sketches)[-2:])
    s = imgs.shape[-1]
    if s % CNN_INPUT_PX == 0:
        f = s // CNN_INPUT_PX
        out = imgs.reshape(len(imgs), CNN_INPUT_PX, f, CNN_INPUT_PX, f).mean((2, 4))
    else:
        from PIL import Image

        out = np.stack([np.asarray(Image.fromarray(im).resize((CNN_INPUT_PX, CNN_INPUT_PX), Image.BOX)) for im in imgs])
    return out[:, None].astype(np.float32)


def sketch_inputs(feature: str, sketches: np.ndarray) -> np.ndarray:
    """What the sketch encoder takes: HOG vectors or CNN images."""
    return hog_features(sketches) if feature == "hog" else cnn_input(sketches)
