"""Shirt: front and back bodice with set-in two-piece sleeves.

Six panels: the bodice front and back (symmetric), and for each arm a front and
a back sleeve half, laid along the A-pose arm with the top seam starting at the
shoulder point. Seams: side, shoulder, armhole (bodice to sleeve half), sleeve
top and underarm. The sleeve cap is solved so that its length equals the
armhole's exactly.

Parameter definition 2 (``PARAMS_VERSION``): ``neck_width`` is the neckline's
width *beyond* the narrowest neckline the neck allows (definition 1 gave the
whole width over the shoulder width and clamped it to that floor, so the lower
third of its range changed nothing), and ``armhole_depth`` is where the armhole's
bottom lies between its two body limits, 1.5 cm below the armpit and halfway
from the chest line to the waist or 0.16 x height below the shoulder point if higher
(definition 1 gave the depth below the shoulder
point, x height, and clamped it to those limits: a third of its range was
clamped). :func:`garment_ops.patterns.migrate.migrate_params` maps old values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from garment_ops.body.measurements import Measurements

from .core import Edge, Interface, Panel, Pattern, Stitch, bezier, line, polyline_length, symmetric_panel
from .params import param
from .sizing import MIN_EASE, arm_angle_deg, arm_frame, arm_girth, needed_girth, torso_girth

SLEEVE_EASE_MIN = 0.08
"""Least ease of a sleeve over the arm girth anywhere along the sleeve."""
NECK_BASE_EASE = 1.15
"""The narrowest neckline: this times the neck base's diameter."""
NECK_WIDTH_HIGH = 0.18
"""The widest neckline beyond the narrowest, x shoulder width: definition 1's widest
(0.55 x shoulder) on a body whose narrowest is 0.37 x shoulder (sampled bodies: 0.37-0.44)."""
NECK_WIDTH_DEFAULT = 0.435 - 0.40777851153836114
"""Definition 1's default (0.435) on the mean body, whose narrowest neckline is
0.4078 x its shoulder width: the reference pattern, so the template, is unchanged."""
ARMHOLE_DEPTH_DEFAULT = 0.7941750961675464
"""Definition 1's default (0.135 x height below the shoulder point) on the mean body."""
ARMPIT_CLEARANCE_CM = 1.5
"""The armhole's bottom lies at least this far below the armpit (the armpit is only
~14 cm below the shoulder point in the A-pose, and smaller armholes held the arm root
in a ring stretched 20-40 % in the drape)."""


def neck_floor(m: Measurements) -> float:
    """Half-width of the narrowest neckline on a body, cm."""
    return NECK_BASE_EASE * m.neck_cm / (2 * np.pi)


ARMHOLE_MAX_DEPTH = 0.16
"""The armhole's bottom lies at most this far below the shoulder point, x height
(definition 1's deepest; on short-waisted bodies the chest-waist limit lies far below it
and an armhole that deep folded the template mesh)."""


def armhole_limits(m: Measurements) -> tuple[float, float]:
    """(highest, lowest) height of the armhole's bottom on a body, cm: ARMPIT_CLEARANCE_CM
    below the armpit, and the higher of halfway from the chest line down to the waist and
    ARMHOLE_MAX_DEPTH below the shoulder point (the lowest wins when they cross)."""
    low = max(0.5 * (m.chest_z_cm + m.waist_z_cm), m.shoulder_z_cm - ARMHOLE_MAX_DEPTH * m.height_cm)
    return max(m.armpit_z_cm - ARMPIT_CLEARANCE_CM, low), low


@dataclass(frozen=True)
class ShirtParams:
    """The 9 dimensions of a shirt."""

    length: float = param(0.28, 0.45, "x height", "side neck point to hem")
    chest_ease: float = param(0.06, 0.35, "x chest", "garment chest girth over the body's")
    hem_width: float = param(0.85, 1.35, "ratio", "hem width over chest width (fitted < 1 < A-line)")
    shoulder_width: float = param(0.92, 1.2, "x shoulder", "shoulder seam end to end, over the body's shoulder width")
    neck_width: float = param(
        0.0, NECK_WIDTH_HIGH, "x shoulder",
        "neckline width beyond the narrowest the neck allows (1.15 x the neck base's diameter), "
        "over the body's shoulder width; widens the neckline and shortens the shoulder seam",
        default=NECK_WIDTH_DEFAULT,
    )
    neck_depth: float = param(0.02, 0.08, "x height", "front neckline drop below the side neck point")
    armhole_depth: float = param(
        0.0, 1.0, "ratio",
        "armhole bottom from 1.5 cm below the armpit (0) to halfway from the chest line to the waist, "
        "at most 0.16 x height below the shoulder point (1); "
        "deepens the armhole and lengthens the sleeve cap",
        default=ARMHOLE_DEPTH_DEFAULT,
    )
    sleeve_length: float = param(0.15, 1.0, "x arm", "sleeve length along the arm from the shoulder point")
    sleeve_taper: float = param(0.6, 1.15, "ratio", "cuff width over sleeve width at the armhole, for a full-length sleeve")


BACK_NECK_DEPTH = 0.012
"""Back neckline drop below the side neck point, x height."""


def _sleeve_half(w0: float, c: float, cap_len: float, top_len: float, w1: float, samples: int = 48):
    """A sleeve half in the arm frame (a along the arm, b up): returns
    (cap, under, cuff, top) polylines, counter-clockwise.

    The cap runs from the top seam start (0, 0) to the underarm (c, -w0); its
    bulge towards -a is solved so that its length is ``cap_len``.
    """
    t = np.linspace(0.0, 1.0, samples + 1)

    def cap(bulge: float) -> np.ndarray:
        return np.stack([c * t**2 - bulge * np.sin(np.pi * t) * (1 - 0.3 * t), -w0 * t], axis=1)

    lo, hi = 0.0, 2.0 * cap_len
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if polyline_length(cap(mid)) < cap_len:
            lo = mid
        else:
            hi = mid
    cap_pts = cap(0.5 * (lo + hi))
    under = line((c, -w0), (top_len, -w1))
    cuff = line((top_len, -w1), (top_len, 0.0))
    top = line((top_len, 0.0), (0.0, 0.0))
    return cap_pts, under, cuff, top


def build(p: ShirtParams, m: Measurements) -> Pattern:
    H = m.height_cm
    zn = m.neck_base_z_cm
    hem_z = zn - p.length * H
    wc = m.chest_cm * (1.0 + p.chest_ease) / 4.0
    sx = p.shoulder_width * m.shoulder_width_cm / 2.0
    nx = neck_floor(m) + p.neck_width * m.shoulder_width_cm / 2.0
    # the shoulder line slopes from the side neck point through the shoulder point
    acro = m.shoulder_width_cm / 2.0
    zs = zn - (zn - m.shoulder_z_cm) * (sx - nx) / max(acro - nx, 1.0)
    # the armhole ends between its two body limits (see armhole_limits)
    z_high, z_low = armhole_limits(m)
    uz = z_high + p.armhole_depth * (z_low - z_high)

    # side seam from the underarm down to the hem, never tighter than the body + MIN_EASE
    wh = p.hem_width * wc
    levels = [uz] + [z for z in (m.chest_z_cm, m.waist_z_cm, m.hip_z_cm) if hem_z + 0.2 < z < uz - 0.2] + [hem_z]
    levels = sorted(set(levels), reverse=True)
    pts = []
    for z in levels:
        design = wc + (wh - wc) * (uz - z) / (uz - hem_z)
        need = needed_girth(m, z + 0.5, z - 0.5) / 4.0 * 1.005
        pts.append((max(design, need), z))
    side = np.array(pts[::-1])  # hem -> underarm
    hem_half = line((0.0, hem_z), (side[0, 0], hem_z), 8)
    u = side[-1]
    arm = bezier(u, (u[0] - 0.6 * (u[0] - sx), uz), (sx, zs - 0.45 * (zs - uz)), (sx, zs))
    shoulder = line((sx, zs), (nx, zn))

    def neck(depth: float) -> np.ndarray:
        zb = zn - depth
        return bezier((nx, zn), (nx, zn - 0.55 * depth), (0.55 * nx, zb), (0.0, zb))

    front = symmetric_panel(
        "bodice_front", "front", "torso", ("hem", hem_half),
        [("side", side), ("armhole", arm), ("shoulder", shoulder)], ("neckline", neck(p.neck_depth * H)),
    )
    back = symmetric_panel(
        "bodice_back", "back", "torso", ("hem", hem_half),
        [("side", side), ("armhole", arm), ("shoulder", shoulder)], ("neckline", neck(BACK_NECK_DEPTH * H)),
    )

    # sleeves: a front and a back half per arm, equal in the frontal layout
    cap_len = polyline_length(arm)
    w_need = arm_girth(m, 0.0) * (1.0 + SLEEVE_EASE_MIN) / 2.0
    w0 = min(max(0.85 * cap_len, w_need), 0.95 * cap_len)
    c = 0.25 * w0
    top_len = max(p.sleeve_length * m.arm_length_cm, c + 4.0)
    # the taper is that of a full-length sleeve; a shorter one is the same block cut
    # off, so it tapers in proportion (a short sleeve with a full taper squeezed the
    # thick top of the arm: edge strain 0.26 at the cuff in the drape)
    taper = 1.0 - (1.0 - p.sleeve_taper) * min(1.0, top_len / m.arm_length_cm)
    w1 = max(taper * w0, arm_girth(m, top_len) * (1.0 + SLEEVE_EASE_MIN) / 2.0)
    cap, under, cuff, top = _sleeve_half(w0, c, cap_len, top_len, w1)
    d, n = arm_frame(m)
    origin = np.array([sx, zs])
    R = np.stack([d, n], axis=1)  # arm frame -> frontal (x, z)
    grain = arm_angle_deg(m)

    def place(a: np.ndarray, mirror: bool) -> np.ndarray:
        w = origin + a @ R.T
        return w * np.array([-1.0, 1.0]) if mirror else w

    panels = [front, back]
    for arm_side, mirror in (("left", False), ("right", True)):
        for side in ("front", "back"):
            # the sleeve half in frontal (x, z); the panel frame mirrors it when
            # it is a back panel or a right-arm one (but not both)
            flip = mirror != (side == "back")
            loop = [("cap", cap), ("under", under), ("cuff", cuff), ("top", top)]
            edges = [Edge(nm, place(pt, mirror) * (np.array([-1.0, 1.0]) if side == "back" else 1.0)) for nm, pt in loop]
            if flip:
                edges = [Edge(e.name, e.points[::-1]) for e in reversed(edges)]
            g = (-grain if not flip else 180.0 + grain) % 360.0
            panels.append(Panel(f"sleeve_{side}_{arm_side}", side, f"sleeve_{arm_side}", tuple(edges), grain_deg=g))

    stitches = []
    for s in ("left", "right"):
        stitches += [
            Stitch(f"side_{s}", Interface("bodice_front", f"side_{s}"), Interface("bodice_back", f"side_{s}")),
            Stitch(f"shoulder_{s}", Interface("bodice_front", f"shoulder_{s}"), Interface("bodice_back", f"shoulder_{s}")),
            Stitch(f"armhole_front_{s}", Interface("bodice_front", f"armhole_{s}"), Interface(f"sleeve_front_{s}", "cap")),
            Stitch(f"armhole_back_{s}", Interface("bodice_back", f"armhole_{s}"), Interface(f"sleeve_back_{s}", "cap")),
            Stitch(f"sleeve_top_{s}", Interface(f"sleeve_front_{s}", "top"), Interface(f"sleeve_back_{s}", "top")),
            Stitch(f"sleeve_under_{s}", Interface(f"sleeve_front_{s}", "under"), Interface(f"sleeve_back_{s}", "under")),
        ]
    return Pattern("shirt", tuple(panels), tuple(stitches))
