"""A design as the service and the UI see it: garment type, parameters, material, body.

Pure: checks a design against the declared ranges (every error names the parameter), and
turns model outputs into JSON-ready payloads. The service (:mod:`workflows.serve`) answers
HTTP with it; simulating a design is orchestration (:mod:`workflows.simulate`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from garment_ops.errors import GarmentError

__all__ = ["Design", "check_design", "describe_types", "mesh_payload", "model_resolution"]


@dataclass(frozen=True)
class Design:
    """One garment on one body, in the domains' own units."""

    garment_type: str
    params: dict
    """Every garment parameter, name -> value (units as ``garment params TYPE`` lists them)."""
    material: dict
    """stretch N/m, bend N*m, shear N/m."""
    betas: np.ndarray
    """(10,) float64 body shape in the box |B_i| <= BETA_BOUND."""

    def to_dict(self) -> dict:
        return {"type": self.garment_type, "params": dict(self.params), "material": dict(self.material),
                "betas": [float(b) for b in self.betas]}


def check_design(garment_type: str, params: Mapping[str, Any] | None = None, material: Mapping[str, Any] | None = None,
                 betas: Any = None) -> Design:
    """Validate a design: unknown types and names, non-numbers, NaN and out-of-range values
    raise :class:`ParameterError` / :class:`GarmentError` naming the parameter and its range.
    Missing parameters take their defaults; ``betas`` None is the mean body."""
    from garment_ops.body.model import NUM_BETAS, validate_betas
    from garment_ops.patterns import params as P
    from garment_ops.patterns.material import Material
    from garment_ops.patterns.sample import garment

    g = garment(garment_type)
    gp = P.from_dict(g.params_cls, {} if params is None else params, partial=True)
    mp = P.from_dict(Material, {} if material is None else material, partial=True)
    b = np.zeros(NUM_BETAS) if betas is None else validate_betas(betas)
    return Design(garment_type, dict(zip(P.names(g.params_cls), map(float, P.to_vector(gp)))),
                  dict(zip(P.names(Material), map(float, P.to_vector(mp)))), b)


def describe_types(types: Mapping[str, Any] | None = None) -> dict:
    """Every garment type's parameters (name, low, high, default, unit, doc, log), the
    material's, and the body space's size and bound — as ``garment params TYPE --json``."""
    from garment_ops.body.model import BETA_BOUND, NUM_BETAS
    from garment_ops.patterns import params as P
    from garment_ops.patterns.material import Material
    from garment_ops.patterns.sample import GARMENTS

    names = list(GARMENTS) if types is None else list(types)
    return {"types": {t: {"params": P.describe(GARMENTS[t].params_cls), "doc": GARMENTS[t].doc} for t in names},
            "material": P.describe(Material),
            "body": {"n_betas": NUM_BETAS, "bound": float(BETA_BOUND), "names": [f"beta{i}" for i in range(NUM_BETAS)]}}


def mesh_payload(verts: np.ndarray, faces: np.ndarray | list, uv: np.ndarray | list | None = None,
                 decimals: int = 5) -> dict:
    """``{"vertices": [[x, y, z]..], "faces": [[i, j, k]..], "uv": [[u, v]..]}`` (metres, z up,
    rounded to ``decimals``: 10 µm). ``faces``/``uv`` may already be lists (cached per model)."""
    v = np.asarray(verts, np.float64)
    if not np.isfinite(v).all():
        raise GarmentError("the mesh has non-finite vertices")
    out = {"vertices": np.round(v, decimals).tolist(),
           "faces": faces if isinstance(faces, list) else np.asarray(faces, np.int64).tolist()}
    if uv is not None:
        out["uv"] = uv if isinstance(uv, list) else np.round(np.asarray(uv, np.float64), decimals).tolist()
    return out


def model_resolution(model) -> str:
    """The template resolution a shape-space model was trained at (its store's)."""
    r = (model.meta.get("data") or {}).get("resolution")
    if r in ("coarse", "default"):
        return r
    from garment_ops.patterns.sample import template

    n = model.pca.mean.size // 3
    for res in ("coarse", "default"):
        if len(template(model.garment_type, res).rest) == n:
            return res
    raise GarmentError(f"cannot tell the resolution of the {model.garment_type} model ({n} vertices)")

