"""Body-derived sizing helpers shared by the garment types.

Everything here reads a :class:`~garment_ops.body.measurements.Measurements`
(centimetres) and returns centimetres.
"""

from __future__ import annotations

import math

import numpy as np

from garment_ops.body.measurements import Measurements

MIN_EASE = 0.02
"""The smallest ease any pattern gives: the garment's girth at chest, waist and
hip (wherever it passes) is at least the body's times (1 + MIN_EASE)."""


def torso_girth(m: Measurements, z_cm: float) -> float:
    """Body torso girth at height ``z_cm``, interpolated between the measured
    chest, waist and hip levels (constant above the chest and below the hip)."""
    zs = np.array([m.hip_z_cm, m.waist_z_cm, m.chest_z_cm])
    gs = np.array([m.hip_cm, m.waist_cm, m.chest_cm])
    # below the hip the two legs together are not wider than the hip
    return float(np.interp(z_cm, zs, gs))


def max_girth(m: Measurements, z_top: float, z_bottom: float) -> float:
    """Largest body torso girth over a band of heights (cm)."""
    zs = np.linspace(min(z_top, z_bottom), max(z_top, z_bottom), 9)
    g = max(torso_girth(m, z) for z in zs)
    for z_m, g_m in ((m.chest_z_cm, m.chest_cm), (m.waist_z_cm, m.waist_cm), (m.hip_z_cm, m.hip_cm)):
        if min(z_top, z_bottom) <= z_m <= max(z_top, z_bottom):
            g = max(g, g_m)
    return g


def needed_girth(m: Measurements, z_top: float, z_bottom: float) -> float:
    """The smallest garment girth allowed over a band of heights: the body's
    largest girth there times (1 + MIN_EASE)."""
    return max_girth(m, z_top, z_bottom) * (1.0 + MIN_EASE)


def arm_girth(m: Measurements, along_cm: float) -> float:
    """Arm girth at a distance ``along_cm`` from the shoulder joint along the arm:
    the upper-arm girth down to mid upper arm, then linear to the wrist."""
    a = m.arm_length_cm
    return float(np.interp(along_cm, [0.0, 0.25 * a, a], [m.upper_arm_cm, m.upper_arm_cm, m.wrist_cm]))


def arm_frame(m: Measurements) -> tuple[np.ndarray, np.ndarray]:
    """Direction of the left arm in the frontal (x, z) plane and its upward normal.

    Returns ``d, n``: unit (2,) vectors; ``d`` points from shoulder to wrist,
    ``n`` is ``d`` turned 90 degrees counter-clockwise (up and outwards).
    """
    j = np.array([m.shoulder_joint_cm[0], m.shoulder_joint_cm[2]])
    w = np.array([m.wrist_joint_cm[0], m.wrist_joint_cm[2]])
    d = (w - j) / np.linalg.norm(w - j)
    n = np.array([-d[1], d[0]])
    return d, n


def arm_angle_deg(m: Measurements) -> float:
    """Angle of the arm below the horizontal in the frontal plane, degrees."""
    d, _ = arm_frame(m)
    return math.degrees(math.atan2(-d[1], d[0]))
