"""How ``normalize_golden.npz`` was made: drawings as users send them, and what
``normalize_user_sketch`` made of them before it was vectorised (main 08598e2), so that
tests/test_sketch_user.py can hold the faster code to the old output.

The drawings: the five pen-and-paper styles of test_sketch_user (fit framing), the
unevenly lit photographed page, and real drapes of a re-sketched store
(/work/data/train-v1-body.zarr: two skirts, a shirt, a kimono) drawn at 512 px as the
UI's canvas sends them (greyscale PNG, opaque RGBA PNG, strokes on a transparent
canvas), read at the canvas's scale as the service does (max_side 448) and once with fit.

    PYTHONPATH=<checkout of 08598e2> python tests/data/sketch/make_normalize_golden.py
"""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
STORE = "/work/data/train-v1-body.zarr"


def encode(im, fmt: str = "PNG") -> np.ndarray:
    buf = io.BytesIO()
    im.save(buf, format=fmt)
    return np.frombuffer(buf.getvalue(), np.uint8)


def cases() -> list[tuple[str, np.ndarray, dict]]:
    """(name, encoded image bytes, normalize_user_sketch keyword arguments)."""
    from PIL import Image

    sys.path.insert(0, str(HERE.parents[1]))
    import test_sketch_user as T

    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.patterns.sample import template
    from garment_ops.sketch import SketchConfig, extract_strokes, frame_strokes, render_sketch
    from garment_ops.sketch.io import to_uint8
    from garment_ops.sketch.shapes import skirt

    fit = {"framing": "fit"}
    v, f = skirt(seed=4)
    strokes = frame_strokes(extract_strokes(v, f, T.CFG), T.CFG)
    out = []
    for name, style in T.STYLES.items():
        im = T.hand_drawn(strokes, **style)
        out.append((name, encode(im), {"config": fit}))
    im = T.hand_drawn(strokes, canvas=(800, 700), scale=3.0, offset=(60, 30), width=6, ink=(30, 30, 30),
                      background=(255, 255, 255))
    a = np.asarray(im, dtype=np.float64)
    yy, xx = np.mgrid[0 : a.shape[0], 0 : a.shape[1]]
    light = 0.35 + 0.65 * (xx / a.shape[1]) * (0.8 + 0.2 * yy / a.shape[0])
    photo = np.where(a < 128, a, np.array([250.0, 240.0, 215.0])) * light[..., None]
    photo += np.random.default_rng(0).normal(0, 3, photo.shape)
    out.append(("unevenly lit photographed page", encode(Image.fromarray(np.clip(photo, 0, 255).astype(np.uint8)), "JPEG"),
                {"config": fit}))
    for t, k in (("skirt", 0), ("skirt", 7), ("shirt", 3), ("kimono", 5)):
        idx = index_store(STORE, t)
        s = read_samples(STORE, t, idx.part("all")[k : k + 1], sketches=False)
        faces = np.asarray(template(t, idx.attrs.get("resolution", "coarse")).faces)
        grey = Image.fromarray(to_uint8(render_sketch(s.verts[0], faces, SketchConfig(size=512))))
        canvas = {"max_side": 448}
        out.append((f"{t} {k}: greyscale PNG at 512 px, canvas", encode(grey), canvas))
        if t == "skirt" and k == 0:
            out.append((f"{t} {k}: opaque RGBA canvas", encode(grey.convert("RGBA")), canvas))
            ink = 255 - np.asarray(grey)
            rgba = np.zeros((*ink.shape, 4), np.uint8)
            rgba[..., 3] = ink
            out.append((f"{t} {k}: strokes on a transparent canvas", encode(Image.fromarray(rgba, "RGBA")), canvas))
            out.append((f"{t} {k}: greyscale PNG, fit", encode(grey), {**canvas, "fit": True}))
    return out


def normalise(data: np.ndarray, kw: dict) -> np.ndarray:
    from garment_ops.sketch import SketchConfig, normalize_user_sketch
    from garment_ops.sketch.io import open_image_bytes

    cfg = SketchConfig(**kw.get("config", {}))
    return normalize_user_sketch(open_image_bytes(data.tobytes()), cfg, max_side=kw.get("max_side", 2048),
                                 fit=kw.get("fit", False))


def main() -> None:
    arrays, meta = {}, []
    for i, (name, data, kw) in enumerate(cases()):
        img = normalise(data, kw)
        u8 = np.round(img * 255).astype(np.uint8)
        assert np.array_equal(u8.astype(np.float32) / 255, img)  # lossless: the output is k / 255
        arrays[f"input_{i}"], arrays[f"output_{i}"] = data, u8
        meta.append({"name": name, "kwargs": kw})
    np.savez_compressed(HERE / "normalize_golden.npz", meta=np.array(json.dumps(meta)), **arrays)
    print(f"{len(meta)} drawings, {(HERE / 'normalize_golden.npz').stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
