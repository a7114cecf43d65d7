"""Pattern samples: a garment type's parameters on a body, meshed in its template topology."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Mapping

import numpy as np

from garment_ops.body.measurements import Measurements
from garment_ops.errors import GarmentError, ParameterError

from . import kimono, shirt, skirt
from . import params as P
from .core import Pattern, slice_width
from .material import Material
from .template import RESOLUTIONS, Template, build_template, triangle_quality


@dataclass(frozen=True)
class GarmentType:
    """One entry of the garment registry."""

    name: str
    params_cls: type
    build: Any  # (params, Measurements) -> Pattern
    doc: str


GARMENTS: dict[str, GarmentType] = {
    "shirt": GarmentType("shirt", shirt.ShirtParams, shirt.build, "set-in sleeve shirt: bodice front/back, two-piece sleeves"),
    "skirt": GarmentType("skirt", skirt.SkirtParams, skirt.build, "two-panel skirt gathered into a two-piece waistband"),
    "kimono": GarmentType("kimono", kimono.KimonoParams, kimono.build, "T-shaped front and back with sleeves cut in one"),
}


def garment(name: str) -> GarmentType:
    """Look a garment type up by name, with a clear error for unknown names."""
    try:
        return GARMENTS[name]
    except KeyError:
        raise GarmentError(f"unknown garment type {name!r}; choose one of {', '.join(GARMENTS)}") from None


@lru_cache(maxsize=1)
def reference_measurements() -> Measurements:
    """The body every template topology is built on: the mean body of the shape space."""
    from garment_ops.body import make_body, measure

    return measure(make_body(None))


PINNED_REFERENCE_TOL_CM = 1e-6
"""How far a type's default pattern on the mean body may lie from its pinned outline."""


@lru_cache(maxsize=1)
def _pinned_outlines() -> dict[str, np.ndarray]:
    from importlib import resources

    with resources.files("garment_ops.patterns").joinpath("data/template_reference.npz").open("rb") as fh:
        with np.load(fh) as z:
            return {k: z[k] for k in z.files}


def pinned_reference(pattern: Pattern) -> Pattern:
    """``pattern`` (a type's default pattern on the mean body) with its edges replaced by the
    pinned reference outlines (``data/template_reference.npz``, see
    ``scripts/pin_template_reference.py``): quality Delaunay refinement gives another
    triangulation for outlines that differ by rounding alone, and every store's drapes
    are in the topology of the pinned ones. Raises GarmentError when the default pattern
    has moved away from its pin (an edit that changes the template: re-pin, and the
    stores built before need rebuilding)."""
    pins = _pinned_outlines()
    panels = []
    for p in pattern.panels:
        edges = []
        for e in p.edges:
            pin = pins.get(f"{pattern.garment_type}/{p.name}/{e.name}")
            if pin is None or pin.shape != e.points.shape or np.abs(pin - e.points).max() > PINNED_REFERENCE_TOL_CM:
                raise GarmentError(
                    f"{pattern.garment_type}: the default pattern's {p.name}/{e.name} is not its pinned reference "
                    "outline: the template topology would change (scripts/pin_template_reference.py re-pins it)"
                )
            edges.append(dataclasses.replace(e, points=pin.copy()))
        panels.append(dataclasses.replace(p, edges=tuple(edges)))
    return dataclasses.replace(pattern, panels=tuple(panels))


@lru_cache(maxsize=None)
def template(garment_type: str, resolution: str = "default") -> Template:
    """The fixed topology of a garment type (built once per process), from its pinned
    default pattern on the mean body (:func:`pinned_reference`)."""
    g = garment(garment_type)
    if resolution not in RESOLUTIONS:
        raise GarmentError(f"unknown resolution {resolution!r}; choose one of {', '.join(RESOLUTIONS)}")
    ref = pinned_reference(g.build(g.params_cls(), reference_measurements()))
    ref.check()
    return build_template(ref, resolution)


@dataclass(frozen=True)
class TemplateMeshData:
    """The template mesh of one sample, flat in pattern space."""

    rest_cm: np.ndarray = field(repr=False)
    """(n, 2) float64: each vertex in its panel's frame, cm."""
    faces: np.ndarray = field(repr=False)
    """(m, 3) int32, counter-clockwise in rest_cm (outward when worn)."""
    vertex_panel: np.ndarray = field(repr=False)
    """(n,) int32 panel index of each vertex."""
    uv: np.ndarray = field(repr=False)
    """(n, 2) float64 UVs at physical scale (metres), same layout for every sample."""


@dataclass(frozen=True)
class PanelInfo:
    """A panel of a sample, with its place in the template."""

    name: str
    side: str
    """"front" or "back": which frame rest_cm is in (see patterns.core)."""
    role: str
    """"torso", "band", "sleeve_left" or "sleeve_right"."""
    grain_deg: float
    """Warp direction in the panel frame, degrees from +u."""
    outline: np.ndarray = field(repr=False)
    """(k,) int template vertex ids of the outline, counter-clockwise."""


@dataclass(frozen=True)
class StitchChains:
    """A seam as two vertex chains: vertex a[i] is sewn to vertex b[i]."""

    name: str
    a: np.ndarray = field(repr=False)
    b: np.ndarray = field(repr=False)
    gather: float
    """Length of chain a over chain b (1.0 for a plain seam)."""


@dataclass(frozen=True)
class PatternSample:
    """A garment of one type with its parameters on one body, meshed in the template topology."""

    garment_type: str
    resolution: str
    params: Any
    material: Material
    measurements: Measurements
    pattern: Pattern = field(repr=False)
    mesh: TemplateMeshData = field(repr=False)
    panels: tuple[PanelInfo, ...] = field(repr=False)
    stitches: tuple[StitchChains, ...] = field(repr=False)
    seed: int | None = None
    """Seed the garment parameters and material were drawn from (None if given)."""
    betas: tuple[float, ...] | None = None
    """Body shape coordinates, when the body came from the shape space."""

    def placement_cm(self, gap_cm: float = 15.0) -> np.ndarray:
        """The flat two-plane layout in 3D: (n, 3) cm, x to the model's left,
        y towards the back, z up. Front panels lie at y = -gap, back panels at
        y = +gap with x = -u (seen from behind)."""
        n = self.mesh.rest_cm.shape[0]
        out = np.zeros((n, 3))
        side = np.array([p.side == "back" for p in self.panels])[self.mesh.vertex_panel]
        out[:, 0] = np.where(side, -self.mesh.rest_cm[:, 0], self.mesh.rest_cm[:, 0])
        out[:, 1] = np.where(side, gap_cm, -gap_cm)
        out[:, 2] = self.mesh.rest_cm[:, 1]
        return out

    def girth_at(self, z_cm: float) -> float:
        """Garment girth at height ``z_cm``: the sum of the widths of the torso
        and band panels along that horizontal line (cm; 0 where it misses)."""
        total = 0.0
        for p in self.pattern.panels:
            if p.role in ("torso", "band"):
                total += slice_width(p.outline(), z_cm)
        return total

    def parameter_vector(self) -> np.ndarray:
        """Garment parameters then material, (d + 3,) float64."""
        return np.concatenate([P.to_vector(self.params), P.to_vector(self.material)])


def coerce_params(garment_type: str, params: Any = None) -> Any:
    """Parameters from None (defaults), a mapping (all names, validated) or a dataclass."""
    g = garment(garment_type)
    if params is None:
        return g.params_cls()
    if isinstance(params, g.params_cls):
        P.validate(params)
        return params
    if isinstance(params, Mapping):
        return P.from_dict(g.params_cls, params)
    raise ParameterError(f"{garment_type} parameters must be a mapping or {g.params_cls.__name__}, got {type(params).__name__}")


def coerce_material(material: Any = None) -> Material:
    if material is None:
        return Material()
    if isinstance(material, Material):
        P.validate(material)
        return material
    if isinstance(material, Mapping):
        return P.from_dict(Material, material, partial=True)
    raise ParameterError(f"material must be a mapping or Material, got {type(material).__name__}")


def sample_params(garment_type: str, rng: np.random.Generator) -> Any:
    """A uniformly sampled parameter set of a garment type."""
    return P.sample(garment(garment_type).params_cls, rng)


def make_sample(
    garment_type: str,
    params: Any = None,
    measurements: Measurements | None = None,
    material: Any = None,
    resolution: str = "default",
    seed: int | None = None,
    betas: Any = None,
) -> PatternSample:
    """Build the pattern of a garment on a body and mesh it in the type's template.

    ``params``: None (defaults), a mapping of every parameter, or the type's
    dataclass. ``measurements``: the body (None: the reference mean body).
    Raises :class:`ParameterError` for bad parameters and :class:`GarmentError`
    when the resulting pattern is not sewable (it never is, inside the ranges).
    """
    g = garment(garment_type)
    p = coerce_params(garment_type, params)
    mat = coerce_material(material)
    m = measurements if measurements is not None else reference_measurements()
    pattern = g.build(p, m)
    pattern.check()
    tpl = template(garment_type, resolution)
    rest = tpl.map(pattern)
    area, _ = triangle_quality(rest, tpl.faces)
    if not np.all(np.isfinite(rest)) or np.min(area) <= 0:
        raise GarmentError(f"{garment_type}: the template mesh folds over for these parameters")
    mesh = TemplateMeshData(rest, tpl.faces, tpl.vertex_panel, tpl.uv(rest))
    panels = tuple(
        PanelInfo(p_.name, p_.side, p_.role, p_.grain_deg, tpl.outline_ids(p_.name)) for p_ in pattern.panels
    )
    stitches = tuple(
        StitchChains(
            s.name,
            tpl.edge_ids(s.a.panel, s.a.edge),
            tpl.edge_ids(s.b.panel, s.b.edge)[::-1].copy(),
            s.gather,
        )
        for s in pattern.stitches
    )
    bt = None if betas is None else tuple(float(b) for b in np.asarray(betas).ravel())
    return PatternSample(garment_type, resolution, p, mat, m, pattern, mesh, panels, stitches, seed, bt)


def random_sample(
    garment_type: str,
    seed: int,
    measurements: Measurements | None = None,
    resolution: str = "default",
    betas: Any = None,
) -> PatternSample:
    """A seeded random sample: garment parameters and material drawn from ``seed`` (an integer >= 0)."""
    from garment_ops.limits import check_seed

    rng = np.random.default_rng(check_seed(seed, "seed", high=None))
    p = sample_params(garment_type, rng)
    mat = P.sample(Material, rng)
    return make_sample(garment_type, p, measurements, mat, resolution, seed=seed, betas=betas)
