"""The sketch configuration: one frozen dataclass that a dataset stores.

Everything that changes what a sketch looks like lives here: image size, line
width, the scale-free contour thresholds, the framing rule's parameters and the
ranges of the seeded augmentation. ``dataclasses.asdict(config)`` is plain JSON.
"""

from __future__ import annotations

import numbers
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from garment_ops.errors import GarmentError
from garment_ops.limits import MAX_SKETCH_SIDE

__all__ = ["AugmentConfig", "FRAMINGS", "SketchConfig"]

FRAMINGS = ("body", "fit")
"""The framing rules: a fixed window of the body's frame, or fit to the drawing."""


@dataclass(frozen=True)
class AugmentConfig:
    """Ranges of the seeded augmentation (each sketch draws its values uniformly).

    Lengths are in output pixels of a ``SketchConfig.size`` image.
    """

    drop_short_px: tuple[float, float] = (2.0, 14.0)
    """Strokes shorter than a threshold drawn from this range are dropped."""
    drop_fraction: float = 0.08
    """Probability that any other stroke shorter than 40 px is dropped too."""
    smooth_px: tuple[float, float] = (0.0, 2.5)
    """Gaussian smoothing of each stroke's points along its length (sigma, px)."""
    wobble_px: tuple[float, float] = (0.0, 1.2)
    """Amplitude of a slow sideways wobble of each stroke (px), like a hand's tremor."""
    width_scale: tuple[float, float] = (0.6, 1.8)
    """Factor on ``SketchConfig.line_width`` for the whole sketch."""
    width_variation: float = 0.35
    """Relative variation of line width between and along strokes (pressure)."""
    blur_px: tuple[float, float] = (0.0, 1.0)
    """Gaussian blur sigma of the finished image (px)."""
    overshoot_px: tuple[float, float] = (0.0, 3.0)
    """Strokes run past their ends by up to this much (px), as a quick hand's do."""
    breaks_per_100px: float = 0.6
    """At most this many gaps (1.5-4 px) per 100 px of line: a line drawn in pieces."""
    rotate_deg: float = 1.5
    """The drawing is turned by up to this angle (degrees) about the image centre."""
    threshold_jitter: float = 0.5
    """Suggestive-contour thresholds are multiplied by exp(U(-j, j))."""
    shift_px: float = 4.0
    """Body framing: the drawing is moved by up to this much (px) in x and in y, as a
    hand puts a garment a little off the mannequin."""
    scale_jitter: float = 0.04
    """Body framing: the drawing is scaled by exp(U(-j, j)) about the image centre
    (about +-4 %: a hand's error in size, well under the 20 % between body sizes)."""


@dataclass(frozen=True)
class SketchConfig:
    """How a mesh becomes a sketch, and how a user sketch is normalised.

    Camera: orthographic, frontal, looking along +y (the body faces -y);
    image right is world +x, image up is world +z.
    """

    size: int = 224
    """Output image side in pixels (square)."""
    line_width: float = 2.0
    """Stroke width in output pixels (round caps and joints)."""
    framing: str = "body"
    """``"body"``: the image is a fixed window of the body's frame (``window``), so a
    drawing keeps its absolute size and position (pixels per metre = size / side).
    ``"fit"``: the drawing's bounding-box diagonal spans ``fill * size`` px, centred
    (scale-free; the framing of stores made before the body framing)."""
    window: tuple[float, float, float] = (0.0, 0.8, 1.6)
    """Body framing: (centre x, centre z, side) in metres of the square the image shows.
    The body stands on z = 0 facing -y, centred on x = 0; this window spans x in
    [-0.8, 0.8] and z in [0, 1.6] m: every garment on every body of the shape space
    (drapes of train-v2: x within +-0.55 m, z within [0.07, 1.51] m), at 140 px/m for 224 px."""
    fill: float = 0.85
    """Fit framing: the diagonal of the drawing's bounding box spans ``fill * size`` px."""
    sc_threshold: float = 0.4
    """Suggestive contours need ``D_w kr * L**2 > sc_threshold`` (L: projected bbox diagonal)."""
    sc_min_angle_deg: float = 15.0
    """Suggestive contours need the angle between normal and view above this (not head-on)."""
    weld_tolerance: float = 1e-5
    """Vertices closer than this fraction of the bbox diagonal are merged first
    (seams repeated for UVs are not boundaries); 0 disables."""
    curvature_smoothing: int = 2
    """Taubin smoothing iterations of a copy of the mesh used for normals and
    curvature (0: none). Removes vertex-scale noise, keeps folds."""
    min_suggestive_px: float = 5.0
    """Suggestive-contour strokes shorter than this (output px) are dropped."""
    contours: bool = True
    """Draw occluding contours (zero set of n.v)."""
    suggestive: bool = True
    """Draw suggestive contours."""
    boundaries: bool = True
    """Draw boundary edges (hems, cuffs, openings)."""
    min_stroke_px: float = 2.0
    """Visible stroke pieces shorter than this (output px) are dropped."""
    zbuffer_scale: int = 2
    """The depth buffer for hidden lines has ``zbuffer_scale * size`` pixels a side."""
    supersample: int = 4
    """Lines are drawn at this many times the output size and box-filtered down."""
    blur_px: float = 0.0
    """Gaussian blur sigma of the finished (unaugmented) image, px."""
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    """Ranges for ``augment_seed`` rendering."""

    def __post_init__(self) -> None:
        if isinstance(self.size, bool) or not isinstance(self.size, numbers.Integral) or not (16 <= int(self.size) <= MAX_SKETCH_SIDE):
            raise GarmentError(f"sketch size must be an integer in [16, {MAX_SKETCH_SIDE}] px, got {self.size!r}")
        if not (0.1 <= self.line_width <= 32):
            raise GarmentError(f"line width must be in [0.1, 32] px, got {self.line_width}")
        if not (0.1 <= self.fill <= 1.0):
            raise GarmentError(f"fill must be in [0.1, 1], got {self.fill}")
        if self.framing not in FRAMINGS:
            raise GarmentError(f"sketch framing must be one of {', '.join(FRAMINGS)}, got {self.framing!r}")
        w = self.window
        if len(w) != 3 or not all(isinstance(v, numbers.Real) and np.isfinite(v) for v in w) or not (0.1 <= w[2] <= 10):
            raise GarmentError(f"sketch window must be (centre x, centre z, side) in metres with side in [0.1, 10], got {w!r}")
        if self.zbuffer_scale < 1 or self.supersample < 1:
            raise GarmentError("zbuffer_scale and supersample must be >= 1")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values (for dataset attributes)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "SketchConfig":
        """Inverse of :meth:`to_dict`; unknown keys raise :class:`GarmentError`."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise GarmentError(f"unknown sketch config keys: {sorted(unknown)}")
        kw = dict(data)
        if isinstance(kw.get("window"), list):
            kw["window"] = tuple(kw["window"])
        if isinstance(kw.get("augment"), dict):
            aug_known = {f.name for f in fields(AugmentConfig)}
            bad = set(kw["augment"]) - aug_known
            if bad:
                raise GarmentError(f"unknown augment config keys: {sorted(bad)}")
            kw["augment"] = AugmentConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in kw["augment"].items()})
        return cls(**kw)
