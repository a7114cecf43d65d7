"""Skirt: front and back panels sewn at the side seams, gathered into a two-piece waistband.

Frames follow :mod:`garment_ops.patterns.core`: front panels (u, v) = (x, z),
back panels (u, v) = (-x, z), centimetres. The side seams of front and back
are translations of one curve, so they have equal length for any parameters.

Parameter definition 2 (``PARAMS_VERSION``): the skirt's hip girth is the body's
hip girth times (1 + ``hip_ease``), *plus* however much the gathered waist is wider
than the least-eased hip (:func:`hip_girth`). Definition 1 took the larger of the
two, so wherever the gathered waist was wider (a strong ``gather``) the whole
lower part of ``hip_ease``'s range changed nothing (24 % of its steps). The side
seam's exponent is ``3 ** flare_curve`` (definition 1: ``1 + 2 flare_curve``, the same
ends): its steps now move the seam about evenly, where the upper half of the old range
moved it less than 1 mm a step on skirts with little flare.
:func:`garment_ops.patterns.migrate.migrate_params` maps old values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from garment_ops.body.measurements import Measurements

from .core import Interface, Pattern, Stitch, bezier, line, symmetric_panel
from .params import param
from .sizing import max_girth, torso_girth

HIP_EASE_LOW = 0.04
"""The least hip ease, x hip girth."""
HIP_EASE_DEFAULT = 0.06511430792572359
"""Definition 1's default (0.145) on the mean body: its gathered top (at the default
gather) is 8.2 cm wider than its hip at the least ease, so the same hip girth takes a
smaller ease here. The reference pattern, so the template, is unchanged."""


FLARE_CURVE_DEFAULT = math.log(2.0) / math.log(3.0)
"""Exponent 2, definition 1's default (0.5 gave 1 + 2 x 0.5)."""


def gathered_top(rise: float, waist_ease: float, band_width: float, gather: float, m: Measurements) -> float:
    """The skirt's girth at its top, where it is gathered into the band, cm."""
    H = m.height_cm
    zw = m.waist_z_cm + rise * H
    zt = zw - band_width * H
    return gather * max_girth(m, zw, zt) * (1.0 + waist_ease)


def hip_girth(hip_ease: float, c_top: float, m: Measurements) -> float:
    """The skirt's girth at the hip, cm: the body's hip x (1 + hip_ease), plus the
    gathered top's excess over the least-eased hip where the top is wider. Strictly
    increasing in ``hip_ease`` (slope: the body's hip girth) and never below ``c_top``."""
    return m.hip_cm * (1.0 + hip_ease) + max(0.0, c_top - m.hip_cm * (1.0 + HIP_EASE_LOW))


@dataclass(frozen=True)
class SkirtParams:
    """The 11 dimensions of a skirt."""

    length: float = param(0.22, 0.50, "x height", "waistline to hem at the side seam")
    rise: float = param(-0.03, 0.0, "x height", "waistline above (0) or below the natural waist")
    waist_ease: float = param(0.03, 0.10, "x waist", "waistband girth over the body's girth")
    hip_ease: float = param(
        HIP_EASE_LOW, 0.25, "x hip",
        "skirt girth at the hip over the body's hip girth (plus the gathered waist's excess over the hip "
        "at the least ease, where it is wider); widens the skirt from the hip down, and the hem with it",
        default=HIP_EASE_DEFAULT,
    )
    flare: float = param(1.0, 2.2, "ratio", "hem girth over the skirt's hip girth")
    flare_curve: float = param(
        0.0, 1.0, "ratio",
        "0: straight A-line from waist to hem; 1: fitted, flaring near the hem (the side seam's exponent "
        "3^flare_curve); shapes the side seam between the hip and the hem, where the skirt flares",
        default=FLARE_CURVE_DEFAULT,
    )
    front_drop: float = param(-0.02, 0.03, "x height", "centre-front hem below (+) or above the side hem")
    back_drop: float = param(0.0, 0.06, "x height", "centre-back hem below the side hem (high-low hem)")
    front_balance: float = param(-0.01, 0.03, "x hip", "how much wider the front is than the back")
    band_width: float = param(0.012, 0.04, "x height", "waistband width")
    gather: float = param(1.0, 1.6, "ratio", "skirt waist length gathered into the waistband")


def build(p: SkirtParams, m: Measurements) -> Pattern:
    H = m.height_cm
    zw = m.waist_z_cm + p.rise * H
    bw = p.band_width * H
    zt = zw - bw
    # the band must pass over the body at every height it covers
    c_band = max_girth(m, zw, zt) * (1.0 + p.waist_ease)
    delta = p.front_balance * m.hip_cm
    g = p.gather
    c_top = g * c_band
    c_hip = hip_girth(p.hip_ease, c_top, m)
    z_hip = min(m.hip_z_cm, zt - 3.0)
    z_side = min(zw - p.length * H, z_hip - 5.0)

    # the side profile (a quarter of the girth) from the hem up to the top: a
    # curve from the top width to the hem width, never tighter than the body's
    # girth with an ease going from the waist ease at the top to the hip ease at
    # the hip and below
    zs = np.linspace(z_side, zt, 48)
    tau = (zt - zs) / (zt - z_side)
    t0, f0 = c_top / 4.0, p.flare * c_hip / 4.0
    design = t0 + (f0 - t0) * tau ** (3.0 ** p.flare_curve)
    # the skirt's own ease at the hip (hip_ease, more where the gathered top widens it)
    ease = np.interp(zs, [z_hip, zt], [c_hip / m.hip_cm - 1.0, p.waist_ease])
    girth = np.array([torso_girth(m, min(z, zt)) if z > z_hip else m.hip_cm for z in zs])
    need = girth * (1.0 + ease) / 4.0
    profile = 0.5 * (design + need + np.sqrt((design - need) ** 2 + 1.0))  # smooth max, 0.5 cm blend

    panels = []
    tops, bands = {}, {}
    for side, sign, drop in (("front", 1.0, p.front_drop), ("back", -1.0, p.back_drop)):
        off = sign * delta / 2.0
        b = c_band / 4.0 + off / g
        t = profile[-1] + off
        tops[side], bands[side] = t, b
        f = profile[0] + off
        zc = z_side - drop * H
        # band
        panels.append(
            symmetric_panel(
                f"band_{side}", side, "band",
                ("band_bottom", line((0.0, zt), (b, zt))),
                [("band_side", line((b, zt), (b, zw)))],
                ("band_top", line((b, zw), (0.0, zw))),
                grain_deg=0.0,
            )
        )
        # skirt body: hem, side seam (hem -> top), top
        hem = bezier((0.0, zc), (0.45 * f, zc), (0.8 * f, 0.5 * (zc + z_side)), (f, z_side))
        side_seam = np.stack([profile + off, zs], axis=1)
        panels.append(
            symmetric_panel(
                f"skirt_{side}", side, "torso",
                ("hem", hem),
                [("side", side_seam)],
                ("top", line((t, zt), (0.0, zt))),
            )
        )
    stitches = []
    for s in ("left", "right"):
        stitches.append(Stitch(f"side_{s}", Interface("skirt_front", f"side_{s}"), Interface("skirt_back", f"side_{s}")))
        stitches.append(Stitch(f"band_side_{s}", Interface("band_front", f"band_side_{s}"), Interface("band_back", f"band_side_{s}")))
    for side in ("front", "back"):
        ratio = tops[side] / bands[side]  # the gather as cut (the design's g, within the 0.5 cm blend)
        stitches.append(Stitch(f"waist_{side}", Interface(f"skirt_{side}", "top"), Interface(f"band_{side}", "band_bottom"), gather=ratio))
    return Pattern("skirt", tuple(panels), tuple(stitches))
