"""Writing a drape: OBJ with UVs, report JSON."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from garment_ops.errors import MeshError


def write_obj_uv(path: str | os.PathLike, verts: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> Path:
    """Wavefront OBJ with one UV per vertex (``f a/a b/b c/c``), metres.

    verts: (n, 3), faces: (m, 3) 0-based, uv: (n, 2)."""
    v = np.asarray(verts, np.float64)
    f = np.asarray(faces, np.int64)
    t = np.asarray(uv, np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or t.shape != (len(v), 2):
        raise MeshError(f"verts (n, 3) and uv (n, 2) expected, got {v.shape} and {t.shape}")
    if not np.isfinite(v).all():
        raise MeshError("verts contain NaN or infinite values")
    lines = ["# garment_ops drape (template topology, metres)\n"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in v.tolist()]
    lines += [f"vt {a:.6f} {b:.6f}\n" for a, b in t.tolist()]
    lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}\n" for a, b, c in f.tolist()]
    path = Path(path)
    with open(path, "w", encoding="ascii") as fh:
        fh.writelines(lines)
    return path


def write_report(path: str | os.PathLike, report: dict) -> Path:
    path = Path(path)
    path.write_text(json.dumps(report, indent=2, sort_keys=False, default=float))
    return path
