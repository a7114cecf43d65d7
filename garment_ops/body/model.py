"""Bodies of the 10-d shape space B: evaluation, validation, sampling, collision proxy.

Evaluation is affine plus a floor shift::

    raw(B)   = mean_verts + sum_i B_i * dir_verts[i]          (exactly linear in B)
    verts(B) = raw(B) - (0, 0, min_z(raw(B)))                 (lowest vertex at z = 0)

Joints get the same shift. ``Body.floor_offset_m`` is the shift that was
subtracted, so ``verts + (0, 0, floor_offset_m)`` is linear in B.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from garment_ops.errors import MeshError, ParameterError

from .basis import load_basis

NUM_BETAS = 10
"""Dimension of the body shape space B."""

BETA_BOUND = 1.0
"""Box of valid shapes: |B_i| <= BETA_BOUND for every component (in standard deviations).

Chosen so that every body in the box, corners included, is a plausible adult woman.
Over all 1024 corners of the box (``scripts/build_body_basis.py`` checks them and
records the ranges in ``data/body_basis.json``): height 148-175 cm, chest 71-113,
waist 54-109, hip 84-125, no arm entering the torso. A bound of 1.5 already gives
corners with a 41 cm waist and a 61 cm chest, 2.0 a 31 cm waist. The sampled
population is N(0, I) truncated to the box (height 161 +- ~5 cm)."""


@dataclass(frozen=True, eq=False)
class Body:
    """One body of the shape space in the fixed A-pose (arms 45 deg down).

    Metres, z up, front is -y, +x is the model's left; the lowest vertex at z = 0.
    """

    betas: np.ndarray
    """(10,) float64: the shape coordinates B."""
    verts: np.ndarray
    """(n, 3) float32, metres."""
    faces: np.ndarray
    """(m, 3) int32, outward triangles (watertight)."""
    joints: dict[str, np.ndarray] = field(default_factory=dict)
    """Joint name -> (3,) float64, metres: pelvis, waist, chest, neck, head,
    shoulder_l/r, elbow_l/r, wrist_l/r, hip_l/r, knee_l/r, ankle_l/r."""
    floor_offset_m: float = 0.0
    """Metres subtracted from z so the floor is at 0 (see the module docstring)."""


def validate_betas(betas) -> np.ndarray:
    """Check a shape vector and return it as (10,) float64.

    Raises ParameterError for a wrong length, a non-numeric or non-finite value,
    or a component outside [-BETA_BOUND, BETA_BOUND] (naming index, value and bound).
    """
    try:
        b = np.asarray(betas, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"body betas must be {NUM_BETAS} numbers: {exc}") from None
    if b.ndim != 1 or b.shape[0] != NUM_BETAS:
        raise ParameterError(f"body betas: expected {NUM_BETAS} values, got {b.size} (shape {b.shape})")
    for i, v in enumerate(b):
        if not math.isfinite(v):
            raise ParameterError(f"body betas[{i}] is {v}, must be a finite number")
    for i, v in enumerate(b):
        if abs(v) > BETA_BOUND:
            raise ParameterError(
                f"body betas[{i}] = {v:g} is out of range: |beta| <= {BETA_BOUND:g} (standard deviations)"
            )
    return b


def sample_betas(rng: np.random.Generator) -> np.ndarray:
    """A random body: B ~ N(0, I) truncated to the box |B_i| <= BETA_BOUND.

    Each component is drawn independently and redrawn until it falls in the box,
    so the same generator state gives the same betas. Returns (10,) float64.
    """
    b = rng.standard_normal(NUM_BETAS)
    out = np.abs(b) > BETA_BOUND
    while out.any():
        b[out] = rng.standard_normal(int(out.sum()))
        out = np.abs(b) > BETA_BOUND
    return b


def raw_verts(betas: np.ndarray) -> np.ndarray:
    """Vertices before the floor shift, exactly linear in B: (n, 3) float32, metres."""
    basis = load_basis()
    flat = basis.dir_verts.reshape(NUM_BETAS, -1)
    return (basis.mean_verts.reshape(-1) + betas.astype(np.float32) @ flat).reshape(-1, 3)


def make_body(betas=None) -> Body:
    """Evaluate the shape space at ``betas`` ((10,) in the box; None = the mean body)."""
    b = np.zeros(NUM_BETAS) if betas is None else validate_betas(betas)
    basis = load_basis()
    verts = raw_verts(b)
    shift = float(verts[:, 2].min())
    verts[:, 2] -= shift
    jflat = basis.dir_joints.reshape(NUM_BETAS, -1)
    joints_arr = (basis.mean_joints.reshape(-1).astype(np.float64) + b @ jflat).reshape(-1, 3)
    joints_arr[:, 2] -= shift
    joints = {name: joints_arr[i].copy() for i, name in enumerate(basis.joint_names)}
    return Body(betas=b.copy(), verts=verts, faces=basis.faces, joints=joints, floor_offset_m=shift)


def check_topology(body) -> None:
    """Raise MeshError unless ``body`` has the vertices and faces of the shape space."""
    basis = load_basis()
    verts = getattr(body, "verts", None)
    faces = getattr(body, "faces", None)
    if verts is None or faces is None or np.shape(verts) != basis.mean_verts.shape or np.shape(faces) != basis.faces.shape:
        raise MeshError(
            f"not a body of the shape space: expected verts {basis.mean_verts.shape} and faces "
            f"{basis.faces.shape}, got {np.shape(verts)} and {np.shape(faces)} (use make_body)"
        )


def collision_proxy(body: Body) -> tuple[np.ndarray, np.ndarray]:
    """Decimated watertight collision mesh that follows the body.

    Its vertices are fixed barycentric combinations of the body's vertices (bound
    once on the mean body), so they lie on the body surface for every B.
    Returns verts (p, 3) float32 metres and faces (q, 3) int32 (~8k faces).
    """
    check_topology(body)
    basis = load_basis()
    tri = body.verts[body.faces[basis.proxy_face_ids]]  # (p, 3, 3)
    verts = np.einsum("pk,pkj->pj", basis.proxy_bary, tri).astype(np.float32)
    return verts, basis.proxy_faces
