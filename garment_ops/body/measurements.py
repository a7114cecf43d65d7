"""Tape-measure figures of a body, in centimetres.

This dataclass is the contract between the body space and everything that is
sized from a body (sewing patterns, placement for draping, evaluation).
Coordinates follow the body mesh: z up, the body faces -y, +x is the model's
left; the floor is z = 0 (the lowest vertex of the body).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from garment_ops.errors import ParameterError

from .basis import load_basis, load_topology
from .geometry import edge_plane_points, hull_perimeter, loop_girth
from .model import check_topology


@dataclass(frozen=True)
class Measurements:
    """Measurements of one body in the fixed A-pose. All values in centimetres."""

    height_cm: float
    """Stature: floor to the top of the head."""
    chest_cm: float
    """Bust girth: horizontal tape-measure (convex hull) girth at chest level, arms excluded."""
    waist_cm: float
    """Natural waist girth: the smallest torso girth between chest and hip."""
    hip_cm: float
    """Hip girth: the largest girth between waist and crotch."""
    arm_length_cm: float
    """Shoulder joint to wrist joint, along the (bent) arm: upper arm + forearm."""
    shoulder_width_cm: float
    """Distance between the two acromion (shoulder point) positions."""
    neck_cm: float
    """Neck base girth."""
    upper_arm_cm: float
    """Upper arm girth halfway between shoulder and elbow, perpendicular to the bone."""
    wrist_cm: float
    """Wrist girth, perpendicular to the forearm."""
    neck_base_z_cm: float
    """Height of the side neck point (where a shoulder seam meets the neckline)."""
    shoulder_z_cm: float
    """Height of the acromion (shoulder point)."""
    armpit_z_cm: float
    """Height of the armpit (lowest point where arm and torso meet)."""
    chest_z_cm: float
    """Height at which chest_cm is measured."""
    waist_z_cm: float
    """Height at which waist_cm is measured."""
    hip_z_cm: float
    """Height at which hip_cm is measured."""
    crotch_z_cm: float
    """Height of the crotch."""
    knee_z_cm: float
    """Height of the knee joint."""
    shoulder_joint_cm: tuple[float, float, float]
    """Left shoulder joint (x, y, z); the right one is its mirror in x."""
    elbow_joint_cm: tuple[float, float, float]
    """Left elbow joint (x, y, z)."""
    wrist_joint_cm: tuple[float, float, float]
    """Left wrist joint (x, y, z)."""

    def to_dict(self) -> dict:
        """Plain JSON-ready dict (tuples become lists)."""
        d = asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


# --------------------------------------------------------------------------- #
# Measuring a body like a tape measure.
# --------------------------------------------------------------------------- #


_Z = np.array([0.0, 0.0, 1.0])
GIRTH_STEP_M = 0.005
"""Spacing of the horizontal slices searched for chest, waist and hip (metres)."""


def _torso_girth_m(verts: np.ndarray, z_m: float) -> float:
    """Horizontal tape girth at height z (metres) of everything but the arms, in metres."""
    pts = edge_plane_points(verts, load_topology().torso_edges, (0.0, 0.0, z_m), _Z)
    return hull_perimeter(pts, _Z)


def _torso_profile(verts: np.ndarray, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """Torso girths (metres) on a grid of heights from z0 to z1 (metres)."""
    zs = np.arange(z0, z1 + 1e-9, GIRTH_STEP_M)
    topo = load_topology()
    e = topo.torso_edges
    ez = verts[e, 2]
    lo, hi = ez.min(axis=1), ez.max(axis=1)
    sel = (hi >= z0) & (lo <= z1)
    e = e[sel]
    return zs, np.array([hull_perimeter(edge_plane_points(verts, e, (0.0, 0.0, z), _Z), _Z) for z in zs])


def girth_at(body, z_cm: float) -> float:
    """Torso girth (cm) at height ``z_cm`` above the floor: horizontal slice, arms
    and hands excluded, convex-hull perimeter (a tape measure spans concavities).

    Below the crotch the tape goes around both legs. Raises ParameterError when
    z_cm is not inside the body's height range.
    """
    check_topology(body)
    height = float(body.verts[:, 2].max()) * 100.0
    if not (isinstance(z_cm, (int, float, np.floating, np.integer)) and np.isfinite(z_cm)):
        raise ParameterError(f"girth height must be a finite number of cm, got {z_cm!r}")
    if not 0.0 < float(z_cm) < height:
        raise ParameterError(f"girth height {float(z_cm):g} cm is outside the body (0 to {height:.1f} cm)")
    return _torso_girth_m(body.verts, float(z_cm) / 100.0) * 100.0


def _cm(v) -> float:
    return round(float(v) * 100.0, 3)


def _cm3(v) -> tuple[float, float, float]:
    return tuple(round(float(x) * 100.0, 3) for x in v)  # type: ignore[return-value]


def measure(body) -> Measurements:
    """Tape-measure figures (cm) of a body (see :class:`Measurements` for each definition).

    Landmarks (acromion, side neck point, armpit, crotch) are fixed vertices chosen
    on the mean body; chest, waist and hip are searched on horizontal slices every
    5 mm. With span = armpit height - crotch height: chest = largest girth in the top
    40 % of the span, waist = smallest girth from 35 % of the span up to 3 cm below
    the chest (at least up to 50 %), hip = largest girth between crotch and waist.
    """
    check_topology(body)
    basis = load_basis()
    topo = load_topology()
    v = np.asarray(body.verts, dtype=np.float64)
    lm = {k: v[i] for k, i in basis.landmarks.items()}
    j = body.joints
    armpit_z = 0.5 * (lm["armpit_l"][2] + lm["armpit_r"][2])
    crotch_z = lm["crotch"][2]

    span = armpit_z - crotch_z
    zs, g = _torso_profile(v, crotch_z + 0.01, armpit_z - 0.01)
    chest_sel = zs >= armpit_z - 0.4 * span
    ic = np.flatnonzero(chest_sel)[np.argmax(g[chest_sel])]
    chest_z, chest = zs[ic], g[ic]
    waist_sel = (zs >= crotch_z + 0.35 * span) & (zs <= max(chest_z - 0.03, crotch_z + 0.5 * span))
    iw = np.flatnonzero(waist_sel)[np.argmin(g[waist_sel])]
    waist_z, waist = zs[iw], g[iw]
    hip_sel = zs <= waist_z
    ih = np.flatnonzero(hip_sel)[np.argmax(g[hip_sel])]
    hip_z, hip = zs[ih], g[ih]

    sh, el, wr = j["shoulder_l"], j["elbow_l"], j["wrist_l"]
    upper = el - sh
    fore = wr - el
    arm_length = np.linalg.norm(upper) + np.linalg.norm(fore)
    mid = 0.5 * (sh + el)
    upper_arm = loop_girth(v, topo.edges, topo.left_arm_face_edges, mid, upper / np.linalg.norm(upper))
    wrist = loop_girth(v, topo.edges, topo.left_arm_face_edges, wr, fore / np.linalg.norm(fore))

    # Neck base: perpendicular to the neck axis, 1 cm above the side neck points.
    axis = j["head"] - j["neck"]
    axis /= np.linalg.norm(axis)
    snp = 0.5 * (lm["side_neck_l"] + lm["side_neck_r"])
    t = (snp[2] + 0.01 - j["neck"][2]) / axis[2]
    neck_origin = j["neck"] + t * axis
    neck = loop_girth(v, topo.edges, topo.neck_face_edges, neck_origin, axis)

    return Measurements(
        height_cm=_cm(v[:, 2].max()),
        chest_cm=_cm(chest),
        waist_cm=_cm(waist),
        hip_cm=_cm(hip),
        arm_length_cm=_cm(arm_length),
        shoulder_width_cm=_cm(np.linalg.norm(lm["acromion_l"] - lm["acromion_r"])),
        neck_cm=_cm(neck),
        upper_arm_cm=_cm(upper_arm),
        wrist_cm=_cm(wrist),
        neck_base_z_cm=_cm(0.5 * (lm["side_neck_l"][2] + lm["side_neck_r"][2])),
        shoulder_z_cm=_cm(0.5 * (lm["acromion_l"][2] + lm["acromion_r"][2])),
        armpit_z_cm=_cm(armpit_z),
        chest_z_cm=_cm(chest_z),
        waist_z_cm=_cm(waist_z),
        hip_z_cm=_cm(hip_z),
        crotch_z_cm=_cm(crotch_z),
        knee_z_cm=_cm(0.5 * (j["knee_l"][2] + j["knee_r"][2])),
        shoulder_joint_cm=_cm3(sh),
        elbow_joint_cm=_cm3(el),
        wrist_joint_cm=_cm3(wr),
    )
