"""Versions of the garment-parameter definitions, and old values mapped to today's.

``PARAMS_VERSION`` numbers the definition of the garment parameters (what each
value means, not only its range). A dataset store records it in each type group's
attributes (``params_version``); a store without it holds definition 1.

Definition 2 (issue 19, "every parameter alive") re-defined the parameters whose
ranges were partly dead (four clamped by the body, one whose steps shrank):

========  ===============  ==========================================  ==========================================
type      parameter        definition 1                                definition 2
========  ===============  ==========================================  ==========================================
kimono    sleeve_length    x arm length, capped by the sleeve's room   x the sleeve's room (cuff 4 cm before wrist)
shirt     neck_width       neckline width x shoulder, floored at the   width beyond that floor, x shoulder
                           narrowest the neck allows
shirt     armhole_depth    below the shoulder point x height, clamped  0 at the upper limit .. 1 at the lower one
                           between two body limits
skirt     hip_ease         hip girth = max(hip x (1 + e), gathered     hip x (1 + e) + the gathered top's excess
                           top)                                        over hip x 1.04
skirt     flare_curve      side-seam exponent 1 + 2 fc                 exponent 3 ** fc (same ends, even steps)
========  ===============  ==========================================  ==========================================

:func:`migrate_params` maps old values (with the sample's body) to the new value
that builds the same pattern. It is exact wherever the old value was alive; where
it was dead (clamped) every old value built one pattern, and the migration gives
the new value of that pattern. What is left is measured by
``benchmarks/bench_param_migration.py`` (old and migrated patterns of stored
samples, max vertex distance) and bounded by ``MIGRATION_TOLERANCE_MM``. Readers of
stores apply it: :func:`garment_ops.learn.data.read_samples`.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, Sequence

import numpy as np

from garment_ops.errors import GarmentError, ParameterError

PARAMS_VERSION = 2
"""The garment-parameter definition this code builds patterns from."""

MIGRATION_TOLERANCE_MM = {"kimono": 0.01, "shirt": 0.01, "skirt": 5.0}
"""How far (max over template vertices, mm) a pattern built from migrated values may lie
from the pattern its old values built. Kimono and shirt migrate exactly. A skirt whose old
``hip_ease`` was dead (the gathered top wider than the eased hip) maps to the least ease:
the old dead values still nudged the side seam through its smooth max with the body's
need (a 0.5 cm blend, so at most 5 mm; that drift was the < 1 mm per step of the dead
range). Measured on 50 stored samples per type of train-v2 (a4001bb's patterns against
migrated ones, coarse): kimono 0, shirt 0, skirt max 2.97 mm, 95th percentile 1.74,
median 0 (``benchmarks/bench_param_migration.py``)."""


def _measurements(betas) -> Any:
    return _measure_cached(tuple(float(b) for b in np.asarray(betas, np.float64).ravel()))


@lru_cache(maxsize=4096)
def _measure_cached(betas: tuple[float, ...]) -> Any:
    from garment_ops.body import make_body, measure

    return measure(make_body(np.array(betas)))


def _kimono(v: dict, m) -> None:
    from . import kimono as K

    f = K.sleeve_frame(v["width_ease"], v["sleeve_depth"], m)
    old = min(v["sleeve_length"] * m.arm_length_cm, f.room)
    v["sleeve_length"] = min(max(old / f.room, K.SLEEVE_LENGTH_LOW), 1.0)


def _shirt(v: dict, m) -> None:
    from . import shirt as S

    half = m.shoulder_width_cm / 2.0
    nx = max(v["neck_width"] * half, S.neck_floor(m))
    v["neck_width"] = min((nx - S.neck_floor(m)) / half, S.NECK_WIDTH_HIGH)
    z_high, z_low = S.armhole_limits(m)
    uz = min(max(m.shoulder_z_cm - v["armhole_depth"] * m.height_cm, z_low), z_high)
    v["armhole_depth"] = 0.0 if z_high - z_low < 1e-9 else (z_high - uz) / (z_high - z_low)


def _skirt(v: dict, m) -> None:
    from . import skirt as K

    c_top = K.gathered_top(v["rise"], v["waist_ease"], v["band_width"], v["gather"], m)
    c_hip = max(m.hip_cm * (1.0 + v["hip_ease"]), c_top)
    base = max(m.hip_cm * (1.0 + K.HIP_EASE_LOW), c_top)
    v["hip_ease"] = min(K.HIP_EASE_LOW + (c_hip - base) / m.hip_cm, 0.25)
    v["flare_curve"] = min(max(math.log1p(2.0 * v["flare_curve"]) / math.log(3.0), 0.0), 1.0)


_STEPS = {1: {"kimono": _kimono, "shirt": _shirt, "skirt": _skirt}}
"""_STEPS[k][type] maps definition k to k + 1 in place (a dict of values, the body's Measurements)."""


def check_version(version: Any, what: str = "params_version") -> int:
    """A definition number as an int in [1, PARAMS_VERSION], or GarmentError."""
    if isinstance(version, bool) or not isinstance(version, (int, np.integer)) or not 1 <= int(version) <= PARAMS_VERSION:
        raise GarmentError(
            f"{what} {version!r} is not a garment-parameter definition this code knows "
            f"(1 to {PARAMS_VERSION}; a newer garment-ops wrote it?)"
        )
    return int(version)


def migrate_params(garment_type: str, names: Sequence[str], values, betas, from_version: int = 1) -> np.ndarray:
    """Garment parameters of definition ``from_version`` -> today's (``PARAMS_VERSION``).

    ``names``: the parameter names in column order (a store's ``param_names``: they
    must be the type's parameters). ``values``: (d,) or (n, d) in the old definition's
    units; ``betas``: (10,) or (n, 10), each row's body. Returns float64 of the shape
    of ``values``: the values that build the same pattern on that body under today's
    definitions (the nearest, clipped to today's ranges, where no value does).
    Parameters whose definition did not change pass through unchanged.
    """
    from .sample import garment

    g = garment(garment_type)
    version = check_version(from_version, "from_version")
    from .params import names as field_names

    known = field_names(g.params_cls)
    names = [str(n) for n in names]
    if sorted(names) != sorted(known):
        raise ParameterError(
            f"{garment_type} parameters to migrate must be {', '.join(known)} (in any order), got {', '.join(names)}"
        )
    vals = np.array(values, dtype=np.float64)
    single = vals.ndim == 1
    vals = np.atleast_2d(vals)
    bet = np.atleast_2d(np.asarray(betas, dtype=np.float64))
    if vals.ndim != 2 or vals.shape[1] != len(names):
        raise ParameterError(f"{garment_type}: {len(names)} parameter values per row expected, got shape {np.shape(values)}")
    if bet.shape[0] != vals.shape[0]:
        raise ParameterError(f"{vals.shape[0]} parameter rows but {bet.shape[0]} rows of betas")
    if version == PARAMS_VERSION or not len(vals):
        return vals[0] if single else vals
    if not np.isfinite(vals).all():
        raise ParameterError(f"{garment_type} parameters to migrate hold non-finite values")
    out = vals.copy()
    for i in range(len(vals)):
        m = _measurements(bet[i])
        row = dict(zip(names, vals[i].tolist()))
        for k in range(version, PARAMS_VERSION):
            _STEPS[k][garment_type](row, m)
        out[i] = [row[n] for n in names]
    return out[0] if single else out
