"""Is every parameter alive? How far a pattern's mesh moves as one parameter steps through its range.

The protocol (issue 19): hold every other parameter at a given value, step one
parameter from the low end of its range to the high end in ``steps`` equal steps
(in its sampling space: log-scaled parameters in log space), build the pattern on
the body each time and mesh it in the type's template, and measure how far the
template vertices move between consecutive steps (the largest displacement over
all vertices, in the panels' frames). A step whose mesh moves less than
``DEAD_STEP_MM`` is *dead*: that stretch of the range changes nothing a drape,
a sketch or a learner can see.

Only the public pattern API is used (``make_sample``, ``garment``, ``specs``), so
``benchmarks/bench_param_ranges.py`` can apply this same protocol to an older
revision's pattern code.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

DEAD_STEP_MM = 1.0
"""A step is dead when no template vertex moves this far (millimetres)."""


@dataclass(frozen=True)
class Sweep:
    """One parameter stepped through its range on one body, the others fixed."""

    garment_type: str
    name: str
    values: np.ndarray = field(repr=False)
    """(steps + 1,) the parameter's values, in its unit."""
    moves_mm: np.ndarray = field(repr=False)
    """(steps,) largest template-vertex displacement between consecutive values, mm."""

    @property
    def dead(self) -> np.ndarray:
        """(steps,) bool: the step moved no vertex as far as DEAD_STEP_MM."""
        return self.moves_mm < DEAD_STEP_MM


def _range_values(spec, steps: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, steps + 1)
    if spec.log:
        return np.exp(math.log(spec.low) + t * (math.log(spec.high) - math.log(spec.low)))
    return spec.low + t * (spec.high - spec.low)


def sweep(garment_type: str, params, name: str, measurements, steps: int = 10, resolution: str = "coarse") -> Sweep:
    """Step parameter ``name`` of ``params`` (the type's dataclass) through its range on
    ``measurements`` and measure the template mesh's moves (see the module docstring)."""
    from garment_ops.errors import ParameterError

    from garment_ops.patterns import make_sample, specs

    spec = {s.name: s for s in specs(type(params))}.get(name)
    if spec is None:
        raise ParameterError(f"{garment_type} has no parameter {name!r}")
    if int(steps) < 1:
        raise ParameterError(f"a sweep needs at least 1 step, got {steps}")
    values = _range_values(spec, int(steps))
    meshes = [
        make_sample(garment_type, dataclasses.replace(params, **{name: float(v)}), measurements,
                    resolution=resolution).mesh.rest_cm
        for v in values
    ]
    moves = np.array([np.linalg.norm(b - a, axis=1).max() * 10.0 for a, b in zip(meshes, meshes[1:])])
    return Sweep(garment_type, name, values, moves)


def dead_shares(garment_type: str, bodies, rng: np.random.Generator, steps: int = 10,
                resolution: str = "coarse") -> dict[str, float]:
    """Per parameter of a type: the share of dead steps over ``bodies`` (Measurements),
    the other parameters drawn from ``rng`` afresh for each body and parameter."""
    from garment_ops.patterns import garment, sample_params, specs

    out: dict[str, list[bool]] = {s.name: [] for s in specs(garment(garment_type).params_cls)}
    for m in bodies:
        for name in out:
            base = sample_params(garment_type, rng)
            out[name].extend(sweep(garment_type, base, name, m, steps, resolution).dead.tolist())
    return {k: float(np.mean(v)) for k, v in out.items()}
