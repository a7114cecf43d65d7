"""The body a drape collides with: its arrays validated (:func:`_body_arrays`)
and its collision proxy (:func:`_collision_mesh`), both metres."""

from __future__ import annotations

import numpy as np

from garment_ops.errors import MeshError


def _body_arrays(body) -> tuple[np.ndarray, np.ndarray]:
    """(verts (k, 3) float64, faces (f, 3) int64) of a body, validated."""
    try:
        v = np.asarray(body.verts, dtype=np.float64)
        f = np.asarray(body.faces, dtype=np.int64)
    except (AttributeError, TypeError, ValueError) as exc:
        raise MeshError(f"body has no usable verts/faces arrays: {exc}") from exc
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4:
        raise MeshError(f"body verts must be (k, 3) with k >= 4, got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 4:
        raise MeshError(f"body faces must be (f, 3) with f >= 4, got {f.shape}")
    if not np.all(np.isfinite(v)):
        raise MeshError("body verts contain NaN or inf")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError("body faces index vertices that do not exist")
    from garment_ops.io import check_mesh

    v, f = check_mesh(v, f, "body")  # the one mesh rule: bounded coordinates, not degenerate
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    if area.sum() <= 1e-6:
        raise MeshError("body mesh has no area")
    if np.ptp(v, axis=0).max() > 5.0:
        raise MeshError("body mesh is larger than 5 m: not a body in metres")
    return v, f


def _collision_mesh(body, verts: np.ndarray, faces: np.ndarray, target_faces: int = 8000) -> tuple[np.ndarray, np.ndarray]:
    """The body's own collision proxy when it has one, else a decimated copy."""
    try:
        from garment_ops.body import Body, collision_proxy
    except ImportError:  # pragma: no cover - the body package is part of the core
        Body = collision_proxy = None
    if Body is not None and isinstance(body, Body):
        try:
            cv, cf = collision_proxy(body)
            cv, cf = np.asarray(cv, np.float64), np.asarray(cf, np.int64)
            if np.all(np.isfinite(cv)) and cf.max() < len(cv):
                return cv, cf
        except (IndexError, ValueError):
            pass
    if len(faces) <= target_faces * 1.2:
        return verts, faces
    import trimesh

    m = trimesh.Trimesh(verts, faces, process=False)
    d = m.simplify_quadric_decimation(face_count=target_faces)
    return np.asarray(d.vertices, np.float64), np.asarray(d.faces, np.int64)
