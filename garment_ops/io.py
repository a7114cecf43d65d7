"""Small shared mesh helpers: the one rule of what a valid triangle mesh is
(:func:`check_mesh`), reading a mesh file within the limits, writing OBJ."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from garment_ops.errors import MeshError
from garment_ops.limits import MAX_COORDINATE, MAX_MESH_BYTES, MAX_MESH_FACES, MAX_MESH_VERTICES

DEGENERATE_AREA = 1e-12
"""A triangle counts as having area when its area exceeds this x the mesh's extent squared."""


def check_mesh(verts, faces, what: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """Validate a triangle mesh; return (verts (n, 3) float64, faces (m, 3) int64).

    The rule (:class:`~garment_ops.errors.MeshError` otherwise): at least 3
    vertices and 1 triangle; integer indices into the vertices; finite
    coordinates within +-:data:`~garment_ops.limits.MAX_COORDINATE`; at most
    :data:`~garment_ops.limits.MAX_MESH_VERTICES` vertices and
    :data:`~garment_ops.limits.MAX_MESH_FACES` triangles; and not degenerate:
    at least one triangle of positive area (relative to the extent). Single
    zero-area triangles inside an otherwise good mesh are allowed, and so are
    boundaries and non-manifold edges (cloth has both).
    """
    try:
        v = np.asarray(verts, dtype=np.float64)
        f = np.asarray(faces)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"{what}: vertices and faces must be numeric arrays ({exc})") from None
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        raise MeshError(f"{what}: vertices must have shape (n>=3, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 1:
        raise MeshError(f"{what}: faces must be a non-empty (m, 3) array of triangles, got {f.shape}")
    if len(v) > MAX_MESH_VERTICES or len(f) > MAX_MESH_FACES:
        raise MeshError(f"{what}: {len(v)} vertices and {len(f)} triangles, more than the {MAX_MESH_VERTICES} "
                        f"and {MAX_MESH_FACES} accepted")
    if not np.issubdtype(f.dtype, np.integer):
        if not np.issubdtype(f.dtype, np.number) or not np.all(np.isfinite(f)) or not np.all(np.equal(np.mod(f, 1), 0)):
            raise MeshError(f"{what}: face indices must be integers")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"{what}: face indices must lie in [0, {len(v) - 1}]")
    f = f.astype(np.int64)
    if not np.all(np.isfinite(v)):
        raise MeshError(f"{what}: vertices contain NaN or infinite coordinates")
    big = float(np.abs(v).max())
    if big > MAX_COORDINATE:
        raise MeshError(f"{what}: a coordinate of {big:.3g} is beyond the +-{MAX_COORDINATE:.0e} accepted")
    extent = float(np.ptp(v[np.unique(f)], axis=0).max())
    cr = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area = 0.5 * np.linalg.norm(cr, axis=1)
    if extent <= 0.0 or not np.any(area > DEGENERATE_AREA * extent * extent):
        raise MeshError(f"{what}: degenerate: no triangle has any area")
    return v, f


def _count_obj(path: Path) -> tuple[int, int]:
    """(vertex lines, face lines) of an OBJ file, counted in 1 MiB blocks (no parsing)."""
    nv = nf = 0
    tail = b"\n"  # the file's first line counts as one after a newline
    with open(path, "rb") as fh:
        while block := fh.read(2**20):
            buf = tail + block  # a 3-byte pattern that spans two blocks is counted once, here
            nv += buf.count(b"\nv ") + buf.count(b"\nv\t")
            nf += buf.count(b"\nf ") + buf.count(b"\nf\t")
            tail = buf[-2:]
    return nv, nf


def read_mesh(path: str | os.PathLike, what: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh file (OBJ, PLY, STL, ... through trimesh) within the limits.

    The file size (:data:`~garment_ops.limits.MAX_MESH_BYTES`) and, for OBJ,
    its vertex and face counts are checked before anything is parsed; the
    mesh read then passes :func:`check_mesh`. Returns (verts float64, faces int64).
    """
    p = Path(path)
    what = what or str(p)
    if not p.exists():
        raise MeshError(f"no such mesh file: {p}")
    if p.is_dir():
        raise MeshError(f"{p} is a directory, not a mesh")
    size = p.stat().st_size
    if size > MAX_MESH_BYTES:
        raise MeshError(f"{p} is {size / 2**20:.0f} MiB, more than the {MAX_MESH_BYTES // 2**20} MiB accepted for a mesh")
    if p.suffix.lower() == ".obj":
        nv, nf = _count_obj(p)
        if nv > MAX_MESH_VERTICES or nf > MAX_MESH_FACES:
            raise MeshError(f"{p} has {nv} vertices and {nf} faces, more than the {MAX_MESH_VERTICES} and "
                            f"{MAX_MESH_FACES} accepted")
    import trimesh

    try:
        mesh = trimesh.load(str(p), force="mesh", process=False)
        faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))))
        verts = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))))
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for unreadable files
        raise MeshError(f"cannot read {p} as a triangle mesh: {exc.__class__.__name__}: {exc}") from None
    if len(faces) == 0 or len(verts) < 3:
        raise MeshError(f"{p} holds no triangles")
    return check_mesh(verts, faces, what)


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
    if v.size and float(np.abs(v).max()) > MAX_COORDINATE:
        raise MeshError(f"verts beyond +-{MAX_COORDINATE:.0e}")
    path = Path(path)
    lines = ["# garment_ops OBJ\n"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in v.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f.tolist()]
    with open(path, "w", encoding="ascii") as fh:
        fh.writelines(lines)
    return path
