"""What a drape returns: status, reason code, vertices and quality figures."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

REASONS = {
    "build_error": "the simulation model could not be built (bad body mesh or pattern)",
    "timeout": "the drape ran out of its CPU-time budget (in any phase) before settling",
    "exploded": "NaN positions or the cloth flew apart",
    "not_static": "the cloth never came to rest (speed or shape still changing)",
    "penetration": "too much of the cloth ended inside the body",
    "self_intersection": "the cloth passes through itself",
    "slid_off": "the garment is not worn where it belongs (slid down or off the arms)",
    "seam_open": "a seam is open",
    "overstretched": "edge strain beyond the tolerance",
}
"""Failure reason codes and their meaning."""


@dataclass(frozen=True)
class Tolerances:
    """Pass/fail thresholds of a drape, in one place."""

    inside_depth_m: float = 0.002
    """A vertex deeper than this inside the body counts as penetrating."""
    max_inside_fraction: float = 0.01
    """Largest share of penetrating vertices for an ok drape."""
    max_penetration_m: float = 0.03
    """Largest penetration depth for an ok drape."""
    max_seam_gap_m: float = 0.006
    """Largest distance between two spring-sewn copies at the end, before the output weld."""
    max_strain_p99: float = 0.20
    """p99 of tensile edge strain (the peaks sit where four panels meet at a
    shoulder point, or at the corners of a gathered waist)."""
    max_strain_p999: float = 0.40
    """p99.9 of tensile edge strain. The single largest edge is reported
    (``strain_max``) but not gated: it sits at re-entrant corners (a kimono's
    armpit, four panels at a shoulder point), stress singularities of the
    continuum where edge strain grows with mesh resolution."""
    max_self_intersections: int = 20
    """Edges crossing a triangle of the cloth."""
    max_mean_speed: float = 0.03
    """m/s, mean vertex speed at the end."""
    max_window_motion_m: float = 0.01
    """Largest vertex displacement over the last settle window."""
    max_anchor_drop_m: float = 0.04
    """Largest mean drop of the waistband / shoulder seams from their placement."""
    max_sleeve_offset_m: float = 0.10
    """Largest distance from a point of the upper arm bone to the nearest sleeve vertex."""
    explode_extent_m: float = 3.0
    """A drape whose box is larger than this exploded."""
    max_equilibrium_mean_m: float | None = 0.005
    """Largest mean displacement of the equilibrium check (the end state continued
    at a quarter of the time step, :attr:`DrapeSettings.equilibrium_frames`) for a
    static drape, metres; None: measured and reported, not gated. A gate with no
    figure (the check not run) fails, except that the Draper drops the gate when
    its settings turn the check off."""
    max_equilibrium_p95_m: float | None = 0.015
    """The same for its p95, metres; None: not gated."""


@dataclass
class Quality:
    """Quality figures of one drape (metres, seconds, m/s)."""

    finite: bool = True
    extent_m: float = 0.0
    inside_fraction: float = 0.0
    """Share of vertices more than ``inside_depth_m`` inside the full-resolution body."""
    max_penetration_m: float = 0.0
    layout_seam_gap_m: float = 0.0
    """Largest distance between two copies welded at build time, in the frontal layout."""
    seam_gap_m: float = 0.0
    """Largest seam gap before the output weld: the distance between two
    spring-sewn copies at the end of the simulation (0 when every seam was
    welded at build time). The output itself is always welded."""
    seam_gaps_m: dict = field(default_factory=dict)
    """Per spring-sewn stitch: its largest gap before the output weld."""
    strain_p99: float = 0.0
    """p99 of tensile edge strain (len / rest - 1, >= 0), against the simulated
    rest shape (gathered edges pre-gathered)."""
    strain_p999: float = 0.0
    strain_max: float = 0.0
    compression_p01: float = 0.0
    """1st percentile of edge strain against the pattern's rest lengths
    (negative: compression, e.g. gathers)."""
    self_intersections: int = 0
    mean_speed: float = 0.0
    max_speed: float = 0.0
    window_motion_m: float = 0.0
    """Largest vertex displacement over the last settle window (shape still changing?)."""
    anchor_drop_m: float = 0.0
    """Mean drop of the anchors (waistband top / shoulder seams) from their placement."""
    anchor_z_m: float = 0.0
    """Mean height of the anchors at the end."""
    anchor_target_z_m: float = 0.0
    """Where they belong: the waist (skirt) or shoulder height (shirt, kimono)."""
    sleeve_offset_m: float = 0.0
    """Largest distance from a point of the upper arm bone to the nearest sleeve vertex (0: no sleeves)."""
    on_arms: bool = True
    equilibrium_mean_m: float = math.nan
    """Equilibrium check: mean vertex displacement, metres, when the end state is
    continued with the same model at a quarter of the time step for
    ``equilibrium_s`` (NaN: not run). An equilibrium of its own material stays put."""
    equilibrium_p95_m: float = math.nan
    """Its p95, metres."""
    equilibrium_max_m: float = math.nan
    """Its largest vertex displacement, metres."""
    equilibrium_s: float = 0.0
    """Simulated seconds of the check."""
    equilibrium_trace: list = field(default_factory=list)
    """[seconds, mean m, p95 m] after each frame of the check."""

    def to_dict(self) -> dict:
        d = asdict(self)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


@dataclass
class DrapeResult:
    """The outcome of one drape.

    ``verts``: (n, 3) float32 metres in the pattern's template topology (same
    count and order as ``sample.mesh.rest_cm``; sewn copies share a position),
    ``faces``: (m, 3) int32 template faces, ``uv``: (n, 2) from the pattern.
    ``verts`` is None only when the model could not be built.
    """

    garment_type: str
    status: str
    reason: str | None
    verts: np.ndarray | None
    faces: np.ndarray
    uv: np.ndarray
    quality: Quality
    frames: int = 0
    sim_time_s: float = 0.0
    seconds: float = 0.0
    """Wall seconds of the drape (all attempts), kernel compile excluded."""
    cpu_seconds: float = 0.0
    """CPU seconds of the draping process (user + system, all its threads) over the
    same span as ``seconds``: what the budget counts (each attempt against its own
    ``budget_s``, see ``history``). Below ``seconds`` when other processes take the
    core; it can exceed it only if several threads run at once."""
    compile_seconds: float = 0.0
    """Kernel compile/load seconds paid by this drape (0 once the Draper is warm)."""
    attempts: int = 1
    settings: dict = field(default_factory=dict)
    message: str = ""
    history: list = field(default_factory=list)
    """One entry per attempt: settings, status, reason, frames, seconds (wall), cpu_seconds."""
    raw_verts: np.ndarray | None = field(default=None, repr=False)
    check_seconds: float = 0.0
    """Wall seconds of the equilibrium check (part of ``seconds``)."""
    """(n, 3) float32 template-topology positions before the output weld
    (spring-sewn copies where the simulation left them)."""

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def report(self) -> dict:
        """JSON-ready report (no arrays)."""
        return {
            "garment_type": self.garment_type,
            "status": self.status,
            "reason": self.reason,
            "reason_text": REASONS.get(self.reason, "") if self.reason else "",
            "message": self.message,
            "quality": self.quality.to_dict(),
            "frames": self.frames,
            "sim_time_s": self.sim_time_s,
            "seconds": self.seconds,
            "cpu_seconds": self.cpu_seconds,
            "compile_seconds": self.compile_seconds,
            "check_seconds": self.check_seconds,
            "attempts": self.attempts,
            "settings": self.settings,
            "history": self.history,
            "n_vertices": int(len(self.uv)),
            "n_faces": int(len(self.faces)),
        }
