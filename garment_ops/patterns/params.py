"""Typed parameter sets: one frozen dataclass per garment type and one for material.

Each field is declared with :func:`param`, which records its range, unit and a
one-line meaning; the parameter vector, its names and its ranges are derived
from the dataclass, never maintained by hand.

Units used for garment dimensions are *relative to the body* (as in the paper):
``"x height"`` means a fraction of stature, ``"x chest"`` a fraction of chest
girth, ``"x arm"`` a fraction of arm length, ``"ratio"`` a plain ratio. So one
parameter vector fits every body.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, TypeVar

import numpy as np

from garment_ops.errors import ParameterError
from garment_ops.limits import clip, echo_names

T = TypeVar("T")


@dataclass(frozen=True)
class ParamSpec:
    """Description of one parameter."""

    name: str
    low: float
    high: float
    unit: str
    doc: str
    default: float
    log: bool = False
    """Sample log-uniformly (stiffnesses spanning decades)."""

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "low": self.low,
            "high": self.high,
            "default": self.default,
            "unit": self.unit,
            "doc": self.doc,
            "log": self.log,
        }


def param(low: float, high: float, unit: str, doc: str, default: float | None = None, log: bool = False) -> Any:
    """Declare a dataclass field with its range, unit and meaning.

    ``default`` is the middle of the range unless given (the geometric middle for
    log-scaled parameters).
    """
    if default is None:
        default = math.sqrt(low * high) if log else 0.5 * (low + high)
    meta = {"low": float(low), "high": float(high), "unit": unit, "doc": doc, "log": log}
    return dataclasses.field(default=float(default), metadata=meta)


def specs(cls: type) -> tuple[ParamSpec, ...]:
    """The :class:`ParamSpec` of every field of a parameter dataclass, in order."""
    out = []
    for f in dataclasses.fields(cls):
        m = f.metadata
        out.append(ParamSpec(f.name, m["low"], m["high"], m["unit"], m["doc"], f.default, m.get("log", False)))
    return tuple(out)


def names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


def to_vector(p: Any) -> np.ndarray:
    """Parameter dataclass -> (d,) float64 vector in field order."""
    return np.array([getattr(p, n) for n in names(type(p))], dtype=np.float64)


def from_vector(cls: type[T], vec: np.ndarray) -> T:
    """(d,) vector in field order -> validated parameter dataclass."""
    vec = np.asarray(vec, dtype=np.float64).reshape(-1)
    n = names(cls)
    if vec.shape[0] != len(n):
        raise ParameterError(f"{cls.__name__} takes {len(n)} values ({', '.join(n)}), got {vec.shape[0]}")
    return from_dict(cls, dict(zip(n, vec.tolist())))


def normalise(p: Any) -> np.ndarray:
    """Map a parameter dataclass to [0, 1]^d (log-scaled parameters in log space)."""
    out = []
    for s in specs(type(p)):
        v = getattr(p, s.name)
        if s.log:
            out.append((math.log(v) - math.log(s.low)) / (math.log(s.high) - math.log(s.low)))
        else:
            out.append((v - s.low) / (s.high - s.low))
    return np.array(out, dtype=np.float64)


def denormalise(cls: type[T], unit_vec: np.ndarray) -> T:
    """Inverse of :func:`normalise`; values are clipped to [0, 1] first."""
    u = np.clip(np.asarray(unit_vec, dtype=np.float64).reshape(-1), 0.0, 1.0)
    vals = {}
    for s, x in zip(specs(cls), u):
        if s.log:
            vals[s.name] = math.exp(math.log(s.low) + x * (math.log(s.high) - math.log(s.low)))
        else:
            vals[s.name] = s.low + x * (s.high - s.low)
    return from_dict(cls, vals)


def validate(p: Any) -> None:
    """Raise :class:`ParameterError` naming the parameter, its value and its range."""
    for s in specs(type(p)):
        v = getattr(p, s.name)
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise ParameterError(f"{type(p).__name__}.{s.name} must be a number, got {clip(v)}")
        v = float(v)
        if not math.isfinite(v):
            raise ParameterError(f"{s.name} = {v} is not a finite number (range [{s.low:g}, {s.high:g}] {s.unit})")
        # a relative tolerance absorbs round-trips through text and float32
        tol = 1e-9 * max(1.0, abs(s.high - s.low))
        if v < s.low - tol or v > s.high + tol:
            raise ParameterError(
                f"{s.name} = {v:g} is out of range [{s.low:g}, {s.high:g}] {s.unit} ({s.doc})"
            )


def from_dict(cls: type[T], values: Mapping[str, Any], *, partial: bool = False) -> T:
    """Build and validate a parameter dataclass from a mapping.

    With ``partial=True`` missing names take their defaults; unknown names are
    always an error (a typo never passes silently).
    """
    if not isinstance(values, Mapping):
        raise ParameterError(f"{cls.__name__} parameters must be a mapping of name to number, got {type(values).__name__}")
    known = names(cls)
    unknown = [k for k in values if k not in known]
    if unknown:
        raise ParameterError(
            f"unknown {cls.__name__} parameter(s) {echo_names(unknown)}; known: {', '.join(known)}"
        )
    missing = [k for k in known if k not in values]
    if missing and not partial:
        raise ParameterError(f"missing {cls.__name__} parameter(s): {', '.join(missing)}")
    kwargs = {}
    for k in known:
        if k in values:
            v = values[k]
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise ParameterError(f"{k} must be a number, got {clip(v)}")
            kwargs[k] = float(v)
    obj = cls(**kwargs)
    validate(obj)
    return obj


def sample(cls: type[T], rng: np.random.Generator) -> T:
    """Uniform (log-uniform where declared) sample inside the ranges."""
    return denormalise(cls, rng.random(len(names(cls))))


def describe(cls: type) -> list[dict]:
    """JSON-ready description of every parameter."""
    return [s.to_dict() for s in specs(cls)]
