"""The shipped 10-d body shape basis (``data/body_basis.npz``), loaded lazily.

Built by ``scripts/build_body_basis.py`` from anny; reading it needs numpy only.
Nothing is read at import: :func:`load_basis` reads the file on first use and
caches it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources

import numpy as np

from .geometry import mesh_edges

NPZ_NAME = "body_basis.npz"
JSON_NAME = "body_basis.json"


@dataclass(frozen=True, eq=False)
class BodyBasis:
    """Mean body and linear shape directions, plus per-topology data.

    Vertices before the floor shift: ``mean_verts + betas @ dir_verts`` (metres).
    """

    mean_verts: np.ndarray
    """(n, 3) float32, metres: the mean body (its lowest vertex at z = 0)."""
    dir_verts: np.ndarray
    """(10, n, 3) float32, metres per unit beta: one standard deviation of each component."""
    faces: np.ndarray
    """(m, 3) int32, outward (counter-clockwise) triangles; watertight, genus 0."""
    joint_names: tuple[str, ...]
    mean_joints: np.ndarray
    """(j, 3) float32, metres."""
    dir_joints: np.ndarray
    """(10, j, 3) float32, metres per unit beta."""
    arm_weight: np.ndarray
    """(n,) float32 in [0, 1]: skinning weight of the vertex on an upper-arm subtree (arm + hand)."""
    landmarks: dict[str, int]
    """Landmark name -> vertex index (acromion_l/r, side_neck_l/r, armpit_l/r, crotch)."""
    proxy_faces: np.ndarray
    """(q, 3) int32: triangles of the collision proxy."""
    proxy_face_ids: np.ndarray
    """(p,) int32: face of the full body each proxy vertex is bound to."""
    proxy_bary: np.ndarray
    """(p, 3) float32: barycentric coordinates of each proxy vertex in that face."""
    meta: dict = field(default_factory=dict)
    """Provenance (anny version, seed, variance kept, ...) from body_basis.json."""

    @property
    def num_betas(self) -> int:
        return int(self.dir_verts.shape[0])


@dataclass(frozen=True, eq=False)
class Topology:
    """Derived, B-independent connectivity used by the measurements."""

    edges: np.ndarray
    """(e, 2) int64 unique edges."""
    face_edges: np.ndarray
    """(m, 3) int64 edge ids per face."""
    arm_faces: np.ndarray
    """(m,) bool: faces on an arm or hand (mean arm weight of the corners > 0.5)."""
    torso_edges: np.ndarray
    """(t, 2) int64: edges of the non-arm faces (torso, head and legs)."""
    left_arm_face_edges: np.ndarray
    """(a, 3) int64: face_edges rows of the left arm's faces (x > 0 on the mean body)."""
    neck_face_edges: np.ndarray
    """(k, 3) int64: face_edges rows of the non-arm faces above the armpits on the mean body."""


@lru_cache(maxsize=1)
def load_basis() -> BodyBasis:
    """Read the shipped basis (once per process)."""
    root = resources.files("garment_ops.body") / "data"
    with resources.as_file(root / NPZ_NAME) as path, np.load(path, allow_pickle=False) as z:
        names = [str(s) for s in z["landmark_names"]]
        basis = BodyBasis(
            mean_verts=z["mean_verts"].astype(np.float32),
            dir_verts=z["dir_verts"].astype(np.float32),
            faces=z["faces"].astype(np.int32),
            joint_names=tuple(str(s) for s in z["joint_names"]),
            mean_joints=z["mean_joints"].astype(np.float32),
            dir_joints=z["dir_joints"].astype(np.float32),
            arm_weight=z["arm_weight"].astype(np.float32),
            landmarks={k: int(v) for k, v in zip(names, z["landmark_verts"])},
            proxy_faces=z["proxy_faces"].astype(np.int32),
            proxy_face_ids=z["proxy_face_ids"].astype(np.int32),
            proxy_bary=z["proxy_bary"].astype(np.float32),
            meta=json.loads((root / JSON_NAME).read_text()),
        )
    for a in (basis.mean_verts, basis.dir_verts, basis.mean_joints, basis.dir_joints):
        a.setflags(write=False)
    return basis


@lru_cache(maxsize=1)
def load_topology() -> Topology:
    """Edges and region masks of the body topology (computed once per process)."""
    b = load_basis()
    edges, face_edges = mesh_edges(b.faces)
    arm_faces = b.arm_weight[b.faces].mean(axis=1) > 0.5
    torso_edges = np.unique(face_edges[~arm_faces].ravel())
    centroid_x = b.mean_verts[b.faces][:, :, 0].mean(axis=1)
    centroid_z = b.mean_verts[b.faces][:, :, 2].mean(axis=1)
    armpit_z = b.mean_verts[b.landmarks["armpit_l"], 2]
    return Topology(
        edges=edges,
        face_edges=face_edges,
        arm_faces=arm_faces,
        torso_edges=edges[torso_edges],
        left_arm_face_edges=face_edges[arm_faces & (centroid_x > 0)],
        neck_face_edges=face_edges[~arm_faces & (centroid_z > armpit_z)],
    )
