"""Reading and writing sketches as 8-bit greyscale PNG (white = 1, black lines)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from garment_ops.errors import GarmentError

__all__ = ["SketchImageError", "to_uint8", "save_png", "load_png", "open_image"]


class SketchImageError(GarmentError):
    """An image that cannot be used as a sketch (not an image, empty, photo-like)."""


def to_uint8(img: np.ndarray) -> np.ndarray:
    """(h, w) float in [0, 1] (or uint8) -> (h, w) uint8."""
    a = np.asarray(img)
    if a.dtype == np.uint8:
        return a
    return np.clip(np.rint(a.astype(np.float64) * 255.0), 0, 255).astype(np.uint8)


def save_png(img: np.ndarray, path: str | Path) -> Path:
    """Write a (h, w) sketch (float in [0, 1] or uint8) as a greyscale PNG."""
    from PIL import Image

    a = np.asarray(img)
    if a.ndim != 2:
        raise SketchImageError(f"a sketch is a 2-D greyscale image, got shape {a.shape}")
    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(to_uint8(a), mode="L").save(path, format="PNG")
    return path


def open_image(path: str | Path):
    """Open an image file with PIL, or raise :class:`SketchImageError`."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    if not path.exists():
        raise SketchImageError(f"no such file: {path}")
    if path.is_dir():
        raise SketchImageError(f"{path} is a directory, not an image")
    try:
        im = Image.open(path)
        im.load()
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise SketchImageError(f"{path} is not a readable image (PNG or JPEG expected): {exc.__class__.__name__}") from None
    return im


def load_png(path: str | Path) -> np.ndarray:
    """Read any image as a (h, w) float32 greyscale sketch in [0, 1], white = 1.

    Transparent pixels are composited over white.
    """
    from PIL import Image

    im = open_image(path)
    if im.mode in ("RGBA", "LA", "PA") or (im.mode == "P" and "transparency" in im.info):
        im = im.convert("RGBA")
        bg = Image.new("RGBA", im.size, (255, 255, 255, 255))
        im = Image.alpha_composite(bg, im)
    return np.asarray(im.convert("L"), dtype=np.float32) / 255.0
