"""Kimono: front and back T-shaped panels with the sleeves cut in one.

The body is a straight panel as wide as the largest torso girth plus ease. The
sleeve is a parallelogram on the body's upper corner: its top line runs from the
shoulder point outwards at a fixed angle below the horizontal (a fraction of
the A-pose arm's angle, since the panel wraps around the torso and the sleeve
then hangs along the arm), its underarm line runs parallel to it from the body's
side, its cuff is square to both. ``sleeve_depth`` is the sleeve's width square
to the arm, ``sleeve_length`` the underarm seam from the side to the cuff as a
fraction of the most the arm allows: the cuff at its longest ends
``WRIST_CLEARANCE_CM`` before the wrist (:func:`sleeve_room`). Front and back
have the same outline but for the neckline.

Parameter definition 2 (``PARAMS_VERSION``): up to definition 1 ``sleeve_length``
was a fraction of the arm's length, capped by that room; on most bodies the cap
was shorter than the range's lower end (the room is 8-44 % of the arm, the
range started at 20 %), so 89 % of the range changed nothing.
:func:`garment_ops.patterns.migrate.migrate_params` maps old values.

A guide line from the shoulder point to the underarm corner splits each half
of a panel into the body and the sleeve for the template mapping.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from garment_ops.body.measurements import Measurements

from .core import Interface, Pattern, Stitch, bezier, line, symmetric_panel
from .params import param
from .sizing import arm_angle_deg, arm_frame

NECK_HALF_WIDTH = 0.22
"""Half the neckline width, x shoulder width."""
FRONT_NECK_DEPTH = 0.06
BACK_NECK_DEPTH = 0.015
"""Neckline drops below the side neck point, x height."""
SLEEVE_ANGLE_FRACTION = 0.75
"""The sleeve's angle below the horizontal, as a fraction of the arm's."""
WRIST_CLEARANCE_CM = 4.0
"""Least distance along the arm from the cuff to the wrist joint."""
SLEEVE_LENGTH_LOW = 0.3
"""The shortest sleeve, x the sleeve's room. Every sleeve of definition 1 was at
least 0.45 of its room (20 % of the arm against a room of at most 44 %), so each
maps to a value of this range; the default (1.0) is definition 1's default on
the mean body, so the template topology is unchanged."""
MIN_SLEEVE_ROOM_CM = 2.0
"""The room is never taken as shorter than this, even on the widest body."""


@dataclass(frozen=True)
class KimonoParams:
    """The 4 dimensions of a kimono."""

    length: float = param(0.35, 0.55, "x height", "side neck point to hem")
    width_ease: float = param(0.10, 0.40, "x hip", "body girth over the body's largest torso girth")
    sleeve_length: float = param(
        SLEEVE_LENGTH_LOW, 1.0, "x room",
        "underarm seam from the side seam to the cuff, over the longest the arm allows "
        "(1: the cuff 4 cm before the wrist); changes how far the sleeve reaches down the arm",
        default=1.0,
    )
    sleeve_depth: float = param(0.10, 0.17, "x height", "sleeve width square to the arm")


@dataclass(frozen=True)
class SleeveFrame:
    """Where the sleeve starts and how long it may be, in the frontal (x, z) plane, cm."""

    wb: float
    """Half the body panel's width."""
    shoulder: np.ndarray
    """(2,) the shoulder point, where the sleeve's top line starts."""
    under: np.ndarray
    """(2,) the underarm corner on the body's side."""
    d: np.ndarray
    """(2,) unit vector along the sleeve, outwards and down."""
    n: np.ndarray
    """(2,) unit vector square to it, upwards."""
    depth: float
    """The sleeve's width square to the arm."""
    room: float
    """The longest underarm seam: its cuff ends WRIST_CLEARANCE_CM before the wrist."""


def sleeve_frame(width_ease: float, sleeve_depth: float, m: Measurements) -> SleeveFrame:
    """The sleeve's start and room on a body for a body width and sleeve depth (cm)."""
    H = m.height_cm
    biggest = max(m.chest_cm, m.waist_cm, m.hip_cm)
    wb = biggest * (1.0 + width_ease) / 4.0
    shoulder = np.array([m.shoulder_width_cm / 2.0 + 1.0, m.shoulder_z_cm + 1.0])
    a = np.radians(SLEEVE_ANGLE_FRACTION * arm_angle_deg(m))
    d = np.array([np.cos(a), -np.sin(a)])  # along the sleeve, outwards and down
    n = np.array([np.sin(a), np.cos(a)])  # square to it, upwards
    # the sleeve reaches at least 3 cm below the armpit at the body's side
    top_at_side = shoulder[1] - (wb - shoulder[0]) * np.tan(a)
    depth = max(sleeve_depth * H, (top_at_side - (m.armpit_z_cm - 3.0)) * np.cos(a))
    under = np.array([wb, top_at_side - depth / np.cos(a)])
    # the cuff ends at least 4 cm before the wrist joint, measured along the arm:
    # a sleeve reaching over the hand caught on it and stretched 20-50 % in the drape
    arm_d, _ = arm_frame(m)
    joint = np.array([m.shoulder_joint_cm[0], m.shoulder_joint_cm[2]])
    mid0 = under + 0.5 * depth * n  # the cuff's midpoint for a zero-length sleeve
    along = m.arm_length_cm - WRIST_CLEARANCE_CM - float((mid0 - joint) @ arm_d)
    room = max(along / max(float(d @ arm_d), 0.5), MIN_SLEEVE_ROOM_CM)
    return SleeveFrame(float(wb), shoulder, under, d, n, float(depth), float(room))


def build(p: KimonoParams, m: Measurements) -> Pattern:
    H = m.height_cm
    zn = m.neck_base_z_cm
    hem_z = zn - p.length * H
    f = sleeve_frame(p.width_ease, p.sleeve_depth, m)
    wb, shoulder, under, depth = f.wb, f.shoulder, f.under, f.depth
    nx = max(NECK_HALF_WIDTH * m.shoulder_width_cm, 1.15 * m.neck_cm / (2 * np.pi))
    length = p.sleeve_length * f.room
    cuff_bot = under + length * f.d
    cuff_top = cuff_bot + depth * f.n

    def neck(dep: float) -> np.ndarray:
        zb = zn - dep
        return bezier((nx, zn), (0.8 * nx, zn - 0.6 * dep), (0.35 * nx, zb), (0.0, zb))

    panels = []
    for side, dep in (("front", FRONT_NECK_DEPTH * H), ("back", BACK_NECK_DEPTH * H)):
        panels.append(
            symmetric_panel(
                f"kimono_{side}", side, "torso", ("hem", line((0.0, hem_z), (wb, hem_z))),
                [
                    ("side", line((wb, hem_z), under)),
                    ("under", line(under, cuff_bot)),
                    ("cuff", line(cuff_bot, cuff_top)),
                    ("top", line(cuff_top, shoulder)),
                    ("shoulder", line(shoulder, (nx, zn))),
                ],
                ("neckline", neck(dep)),
                guides=(("shoulder", "start", "under", "start"),),
            )
        )
    stitches = []
    for s in ("left", "right"):
        for e in ("side", "under", "top", "shoulder"):
            stitches.append(Stitch(f"{e}_{s}", Interface("kimono_front", f"{e}_{s}"), Interface("kimono_back", f"{e}_{s}")))
    return Pattern("kimono", tuple(panels), tuple(stitches))
