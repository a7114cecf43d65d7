"""The settings of one drape attempt: :class:`DrapeSettings`, their ranges
(:data:`SETTING_RANGES`) and the checked way to override them (:func:`settings_with`).

Pure: no Warp or Newton; a build config checks its ``drape`` overrides here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, replace


@dataclass(frozen=True)
class DrapeSettings:
    """Solver and settling settings of one attempt."""

    fps: float = 60.0
    """Frames per simulated second (collision detection and settle checks run per frame)."""
    substeps: int = 5
    """Solver steps per frame: dt = 1 / (fps * substeps) (300 Hz by default).

    Measured on a default-resolution skirt: the end shapes at 300 Hz / 3
    iterations and 600 Hz / 2 iterations differ by 7 mm on average (17 mm p95),
    300 Hz and 1200 Hz by 22 mm (53 mm p95): Style3D's fixed matrix damps
    out-of-plane motion at large steps (NOTES.md), so coarser steps settle a
    little early with less sag. The retry halves the step."""
    iterations: int = 3
    """Style3D non-linear iterations per step."""
    linear_iterations: int = 5
    """PCG iterations per non-linear iteration. On the CPU a step's cost is
    mostly Warp's per-launch overhead, and PCG iterations are most of the
    launches: 5 instead of 10 made default skirts ~27 % faster, all still ok,
    the end shapes 1 cm apart on average (the time step changes them as much)."""
    min_frames: int = 12
    max_frames: int = 240
    settle_window: int = 6
    """Frames over which the shape must have stopped changing."""
    settle_mean_speed: float = 0.005
    """m/s. Slack cloth near equilibrium creeps at a steady speed under Style3D's
    fixed matrix (a default skirt at 0.16 mm per frame, ~1 cm/s), so a loose rule
    stops it early: with the earlier 0.02 m/s and 4 mm the 0.5 s quarter-step continuation
    (benchmarks/bench_equilibrium.py) moved default drapes 6.0 / 12.4 mm (skirts,
    median mean / p95; seed 0 13.4 / 29.2), 4.9 / 11.5 (shirts), 4.9 / 9.9
    (kimonos); with 0.005 m/s and 2 mm 4.7 / 10.1 (seed 0 5.2 / 16.5), 2.8 /
    8.1 and 3.8 / 6.3 (issue 12)."""
    settle_motion_m: float = 0.002
    """Largest vertex displacement over the settle window, metres."""
    budget_s: float = 90.0
    """Budget of one attempt in CPU seconds of the simulating process (so a busy
    machine does not change the outcome); the wall clock stops an attempt only at
    ``WALL_FACTOR`` x this plus ``WALL_SLACK_S`` (a safety stop). Running out in any
    phase ends the attempt with reason ``timeout``."""
    gap_m: float = 0.015
    """Distance of the placed cloth from the body, metres."""
    placement_clearance_m: float = 0.006
    """Placed vertices inside the collision body or closer than this are moved this far outside."""
    contact_ke: float = 1.0e3
    contact_kd: float = 1.0e-2
    contact_mu: float = 0.5
    contact_gap_m: float = 0.012
    """Soft-contact detection distance added to the particle radius."""
    particle_radius_m: float = 0.004
    collide_every_step: bool = True
    """Body collision detection before every solver step, not once per frame
    (measured: a kimono sleeve falling onto the arm moved more than the
    1.6 cm contact margin within one frame and passed 3 cm into the elbow)."""
    self_collision: bool = True
    """Cloth self-collision, for every garment type. Sleeves over the
    bodice start tangled without it, and flared skirts falling as soft cloth
    fold onto themselves (3 of 8 random skirts failed self_intersection
    without it). Costs ~40 % of a step with its broad phase once per frame."""
    untangle_check_frames: int = 4
    """Edge-face untangling (the self-collision part that pulls apart cloth
    passing through itself) runs only while a tangle test finds crossings
    (:mod:`~garment_ops.drape.tangle`): the test runs at the start of every
    phase and every this many frames until one finds crossings; from then on
    it runs in every frame until ``untangle_release_tests`` tests in a row find
    none, once per model.
    0: untangling in every step, ungated (the behaviour before issue 20)."""
    untangle_release_tests: int = 3
    """Clean tangle tests in a row (one every ``untangle_check_frames`` frames)
    after which untangling stops again, once per model; cloth that crosses
    again after that untangles in every frame of the model. Kimonos and shirts
    cross where their seams are welded and come apart within a few frames.
    0: on for good from the first crossing."""
    sew_stiffness: float = 0.25
    """Sewing springs: stiffness as a fraction of the explicit limit m / dt^2 of the lighter copy."""
    sew_damping: float = 0.5
    """Sewing springs: damping as a fraction of m / dt."""
    sew_speed: float = 0.5
    """Sewing springs: their rest length shrinks from the placed gap to zero at this speed, m/s."""
    sew_close_m: float = 0.004
    """Sewing ends (and the seams are welded) when every spring-sewn gap is below this..."""
    sew_max_frames: int = 40
    """... or after this many frames."""
    drape_stretch: float | None = None
    """A fixed stretch stiffness of the soft drape phase, N/m, instead of the
    :attr:`drape_strain` rule (None: the rule). Until issue 12 the recipe was a
    fixed 10 N/m for 30 frames: a default skirt hung ~9 % long under it and a
    Cusick specimen of chiffon-like cloth draped like a stiff woven (DC 62 %)."""
    drape_strain: float | None = 0.02
    """Strain the soft drape phase lets the cloth hang at under its own weight
    (None, with :attr:`drape_stretch` None too: no soft phase).

    Style3D's fixed system matrix holds slack cloth in its placed shape: it
    resists out-of-plane motion as if it were stretching, by a factor that
    grows with the membrane stiffness, so a flared hem that must buckle into
    folds to fall stays a rigid cone (a hanging 1 m trapezoid of 950 N/m cloth
    did not move in 2 s at 300 Hz and drooped 4 cm at 2400 Hz). So the cloth
    first falls for :attr:`drape_frames` frames with its stretch and shear
    scaled down (bend unchanged: the folds form under the real bending
    rigidity) while the vertices it hangs from are held
    (:func:`~garment_ops.drape.sewing.support_vertices`), then settles
    with the real material, unpinned, until static. The end state is an
    equilibrium of the real material; the soft phase is only the path to it.

    The soft stiffness is ``rho * g * L / drape_strain`` N/m (:func:`soft_stretch`),
    ``L`` the farthest any vertex is from a support, so the cloth hangs about
    this strain long whatever its size and mesh: 34-57 N/m on default garments,
    4.4 N/m on a Cusick specimen's 6 cm overhang. Cloth hung too soft comes out
    stretched and must contract under the real material, which Style3D does
    slowly out of plane; too stiff, it does not fall. Measured (issue 12): the
    Cusick test then gives DC 22 % (chiffon-like bend) to 82 % (denim-like),
    6-9 folds, within 0.9 points at half the time step at both ends; default
    drapes continued 0.5 s at a quarter step move 4.2 / 10.6 mm (skirts, median
    mean / p95), 4.3 / 8.1 (shirts), 2.3 / 5.4 (kimonos), with the stricter static
    rule (``settle_mean_speed=0.005, settle_motion_m=0.002, max_frames=240``)."""
    drape_frames: int = 60
    """Frames of the soft drape phase (1 s at the default 60 frames per second)."""
    drape_hold_frames: int = 0
    """Frames of the real material with the supports still held, between the soft
    phase and the release: soft cloth that hung stretched contracts while its
    supports cannot slide. Measured (default skirt, seed 0, 0.5 s quarter-step
    continuation, mean / p95): 6 frames after a 60-frame fall at 10 N/m 7.4 /
    18.7 mm (13.4 / 29.2 for the earlier 10 N/m, 30-frame recipe), after one at 30 N/m 7.9 / 16.5
    (5.5 / 12.9 without), so it is off by default."""
    relax_stretch: float | None = None
    """Stretch stiffness of a relax phase between the soft fall and the real
    material, N/m (None: no such phase): the cloth, free, settles at this
    stiffness (stretch and shear scaled as in the soft phase) for up to
    :attr:`relax_frames` frames or until static. Style3D's matrix slows the
    out-of-plane creep towards equilibrium in proportion to the membrane
    stiffness, while the last few per cent of in-plane contraction left for the
    real material is what its matrix handles well. Measured (default skirt,
    seed 0, as :attr:`drape_hold_frames`): 100 N/m for up to 40 frames 9.2 /
    22.9 mm, so it is off by default."""
    relax_frames: int = 0
    """Most frames of the relax phase."""
    equilibrium_frames: int = 3
    """Frames of the equilibrium check (0: none): the end state is continued with
    the same model and material at a quarter of the time step
    (:data:`EQUILIBRIUM_STEP_DIVISOR`) and its displacement is reported in the
    quality figures (``equilibrium_mean_m``, ``equilibrium_p95_m``), which
    :class:`~garment_ops.drape.result.Tolerances` gate (5 / 15 mm): a drape that
    still moves is ``not_static``. The returned drape is the end state before the
    check. 0 turns the check and its gate off."""
    device: str = "cpu"
    """Warp device the drape runs on: "cpu" or "cuda" (the resolved form of a
    build config's or ``garment drape``'s cpu | cuda | auto, see
    :func:`~garment_ops.drape.device.resolve_device`). Every model, array and
    launch of the drape is put on it."""
    replay: bool = True
    """Record each phase's solver steps once and replay them for the rest of the
    phase and in the equilibrium check (:mod:`~garment_ops.drape.replay`): the
    same drape bit for bit, without the per-launch Python cost of the ~610 Warp
    launches of a frame. False: every step launched from Python."""

    def __post_init__(self) -> None:
        check_settings(self)

    def gentler(self) -> "DrapeSettings":
        """The retry setting: half the time step, two more iterations, longer budget."""
        return replace(
            self,
            substeps=self.substeps * 2,
            iterations=self.iterations + 1,
            self_collision=True,
            budget_s=self.budget_s * 1.5,
            max_frames=int(self.max_frames * 1.5),
        )


EQUILIBRIUM_STEP_DIVISOR = 4
"""The equilibrium check runs at dt / EQUILIBRIUM_STEP_DIVISOR."""

WALL_FACTOR = 4.0
"""An attempt stops by the wall clock at WALL_FACTOR x its CPU budget + WALL_SLACK_S."""
WALL_SLACK_S = 30.0

SETTING_RANGES: dict = {
    # name: (type, low, high, low excluded); type "int", "float", "bool", "float?" (a number or None)
    # or "choice" (low: the allowed strings)
    "fps": ("float", 1.0, 10_000.0, False),
    "substeps": ("int", 1, 10_000, False),
    "iterations": ("int", 1, 1_000, False),
    "linear_iterations": ("int", 1, 1_000, False),
    "min_frames": ("int", 0, 1_000_000, False),
    "max_frames": ("int", 1, 1_000_000, False),
    "settle_window": ("int", 1, 10_000, False),
    "settle_mean_speed": ("float", 0.0, 100.0, True),
    "settle_motion_m": ("float", 0.0, 10.0, True),
    "budget_s": ("float", 0.0, 1.0e6, True),
    "gap_m": ("float", 0.0, 1.0, False),
    "placement_clearance_m": ("float", 0.0, 0.5, False),
    "contact_ke": ("float", 0.0, 1.0e9, True),
    "contact_kd": ("float", 0.0, 1.0e6, False),
    "contact_mu": ("float", 0.0, 10.0, False),
    "contact_gap_m": ("float", 0.0, 1.0, False),
    "particle_radius_m": ("float", 0.0, 0.1, True),
    "collide_every_step": ("bool", None, None, False),
    "self_collision": ("bool", None, None, False),
    "untangle_check_frames": ("int", 0, 1_000_000, False),
    "untangle_release_tests": ("int", 0, 1_000_000, False),
    "sew_stiffness": ("float", 0.0, 10.0, True),
    "sew_damping": ("float", 0.0, 10.0, False),
    "sew_speed": ("float", 0.0, 100.0, True),
    "sew_close_m": ("float", 0.0, 1.0, True),
    "sew_max_frames": ("int", 0, 1_000_000, False),
    "drape_strain": ("float?", 0.0, 1.0, True),
    "drape_stretch": ("float?", 0.0, 1.0e6, True),
    "drape_frames": ("int", 0, 1_000_000, False),
    "drape_hold_frames": ("int", 0, 1_000_000, False),
    "relax_stretch": ("float?", 0.0, 1.0e6, True),
    "relax_frames": ("int", 0, 1_000_000, False),
    "equilibrium_frames": ("int", 0, 1_000_000, False),
    "device": ("choice", ("cpu", "cuda"), None, False),
    "replay": ("bool", None, None, False),
}
"""Type and range of every :class:`DrapeSettings` field (a build config's ``drape``
overrides are checked against it; a test keeps it complete)."""


def check_settings(s) -> None:
    """Raise :class:`~garment_ops.errors.ParameterError` naming the first field of
    ``s`` (a DrapeSettings) of the wrong type or out of its range."""
    from garment_ops.errors import ParameterError
    from garment_ops.limits import check_number, clip

    for f in dataclasses.fields(s):
        kind, low, high, low_open = SETTING_RANGES[f.name]
        v = getattr(s, f.name)
        what = f"drape setting {f.name}"
        if kind == "bool":
            if not isinstance(v, bool):
                raise ParameterError(f"{what} must be true or false, got {clip(v)}")
        elif kind == "float?" and v is None:
            continue
        elif kind == "choice":
            if not isinstance(v, str) or v not in low:
                raise ParameterError(f"{what} must be one of {', '.join(low)}, got {clip(v)}")
        else:
            check_number(v, what, low, high, low_open=low_open, integer=kind == "int")
    if s.min_frames > s.max_frames:
        raise ParameterError(f"drape setting min_frames ({s.min_frames}) must not exceed max_frames ({s.max_frames})")


def settings_with(overrides, base=None) -> "DrapeSettings":
    """``base`` (default DrapeSettings()) with ``overrides`` {field: value}: unknown
    names, wrong types and values out of range are a ParameterError."""
    from garment_ops.errors import ParameterError
    from garment_ops.limits import echo_names

    base = base or DrapeSettings()
    known = {f.name for f in dataclasses.fields(DrapeSettings)}
    bad = [k for k in overrides if k not in known]
    if bad:
        raise ParameterError(f"unknown drape setting(s) {echo_names(bad)}; known: {', '.join(sorted(known))}")
    return replace(base, **dict(overrides))
