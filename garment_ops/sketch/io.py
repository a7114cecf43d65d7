"""Reading and writing sketches as 8-bit greyscale PNG (white = 1, black lines)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from garment_ops.errors import GarmentError
from garment_ops.limits import MAX_IMAGE_BYTES, MAX_IMAGE_PIXELS

__all__ = ["SketchImageError", "grey_png_bytes", "to_uint8", "save_png", "load_png", "open_image", "open_image_bytes"]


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


def grey_png_bytes(img: np.ndarray, level: int = 1) -> bytes:
    """A (h, w) uint8 greyscale image as a PNG file's bytes: lossless, rows unfiltered and
    deflated at zlib ``level``. A sketch is mostly white rows, which deflate well without
    PNG's row filters; PIL's encoder spends ~4x the time on them for the same size."""
    import struct
    import zlib

    a = np.asarray(img)
    if a.ndim != 2 or a.dtype != np.uint8 or a.size == 0:
        raise GarmentError(f"a greyscale PNG needs a non-empty (h, w) uint8 image, got {a.shape} {a.dtype}")
    h, w = a.shape
    raw = np.zeros((h, w + 1), np.uint8)  # each row: filter type 0 (none), then its pixels
    raw[:, 1:] = a

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw.tobytes(), level)) + chunk(b"IEND", b""))


def open_image(path: str | Path):
    """Open an image file with PIL, or raise :class:`SketchImageError`.

    The file size (:data:`~garment_ops.limits.MAX_IMAGE_BYTES`) and the pixel
    count its header claims (:data:`~garment_ops.limits.MAX_IMAGE_PIXELS`) are
    checked before any pixel is decoded, so a decompression bomb costs nothing.
    """
    path = Path(path)
    if not path.exists():
        raise SketchImageError(f"no such file: {path}")
    if path.is_dir():
        raise SketchImageError(f"{path} is a directory, not an image")
    size = path.stat().st_size
    if size > MAX_IMAGE_BYTES:
        raise SketchImageError(f"{path} is {size / 2**20:.0f} MiB, more than the {MAX_IMAGE_BYTES // 2**20} MiB accepted")
    return _open_checked(path, str(path), MAX_IMAGE_PIXELS)


def open_image_bytes(data: bytes, name: str = "the upload", *, max_bytes: int = MAX_IMAGE_BYTES,
                     max_pixels: int = MAX_IMAGE_PIXELS):
    """Open an image held in memory (an upload) with PIL, or raise :class:`SketchImageError`.

    The byte count and the pixel count the header claims are checked before any
    pixel is decoded (a decompression bomb is refused from its header)."""
    import io

    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise SketchImageError(f"{name} must be bytes, got {type(data).__name__}")
    if len(data) == 0:
        raise SketchImageError(f"{name} is empty")
    if len(data) > max_bytes:
        raise SketchImageError(f"{name} is {len(data) / 2**20:.1f} MiB, more than the {max_bytes / 2**20:g} MiB accepted")
    return _open_checked(io.BytesIO(bytes(data)), name, max_pixels)


def _open_checked(src, name: str, max_pixels: int):
    import warnings

    from PIL import Image, UnidentifiedImageError

    too_large = f"{name} is larger than the {max_pixels / 1e6:g} megapixels accepted"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            im = Image.open(src)  # reads the header only
            w, h = im.size
            claimed = w * h
            if claimed <= max_pixels:
                im.load()
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise SketchImageError(too_large) from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError, EOFError) as exc:
        raise SketchImageError(f"{name} is not a readable image (PNG or JPEG expected): {exc.__class__.__name__}") from None
    if claimed > max_pixels:
        raise SketchImageError(f"{name} is {w}x{h} px, more than the {max_pixels / 1e6:g} megapixels accepted")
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
