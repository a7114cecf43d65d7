"""Cloth material: the three stiffness parameters shared by all garment types.

These are physical values handed to the cloth solver (see ``garment_ops.drape``).
Ranges are log-scaled because real fabrics span decades of stiffness.
"""

from __future__ import annotations

from dataclasses import dataclass

from .params import param


@dataclass(frozen=True)
class Material:
    """Stretch, bend and shear stiffness of the cloth."""

    stretch: float = param(300.0, 3000.0, "N/m", "in-plane stretch stiffness along warp and weft", log=True)
    bend: float = param(1e-6, 5e-5, "N*m", "bending rigidity (chiffon ~2e-6, denim ~5e-5)", log=True)
    shear: float = param(30.0, 300.0, "N/m", "in-plane shear stiffness", log=True)
