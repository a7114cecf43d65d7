"""Tape-measure figures of a body, in centimetres.

This dataclass is the contract between the body space and everything that is
sized from a body (sewing patterns, placement for draping, evaluation).
Coordinates follow the body mesh: z up, the body faces -y, +x is the model's
left; the floor is z = 0 (the lowest vertex of the body).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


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
