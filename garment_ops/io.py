"""Small shared mesh I/O helpers."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from garment_ops.errors import MeshError


def write_obj(path: str | os.PathLike, verts: np.ndarray, faces: np.ndarray) -> Path:
    """Write a triangle mesh as Wavefront OBJ (1-based indices, 6 decimals).

    verts: (n, 3) float, in the mesh's unit (metres for bodies); faces: (m, 3) int,
    0-based. Raises MeshError for wrong shapes, non-finite vertices or out-of-range
    indices; OSError from the file system passes through. Returns the path.
    """
    v = np.asarray(verts, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"verts must have shape (n, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise MeshError(f"faces must be integers of shape (m, 3), got {f.dtype} {f.shape}")
    if not np.isfinite(v).all():
        raise MeshError("verts contain NaN or infinite values")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise MeshError(f"face indices must be in [0, {len(v)}), got [{f.min()}, {f.max()}]")
    path = Path(path)
    lines = ["# garment_ops OBJ\n"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in v.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f.tolist()]
    with open(path, "w", encoding="ascii") as fh:
        fh.writelines(lines)
    return path
