"""Cloth material: the three stiffness parameters shared by all garment types.

These are physical values handed to the cloth solver; the mapping to Style3D's
``tri_aniso_ke`` / ``edge_aniso_ke`` is in :mod:`garment_ops.drape.stiffness`
(stretch and shear are membrane stiffnesses, force per unit width per unit
strain; bend is a bending rigidity, moment per unit width per unit curvature;
``edge_aniso_ke = bend / 3.2``). Ranges are log-scaled because real fabrics span
decades of stiffness: Kawabata bending rigidity runs from ~1e-6 N*m (chiffon)
to ~5e-5 N*m (denim); shear stiffness 0.5-5 gf/cm/deg is ~30-300 N/m; the
initial (low-strain) tensile stiffness of woven and knitted apparel fabrics is
a few hundred to a few thousand N/m. Areal density is fixed
(``garment_ops.drape.stiffness.DENSITY``, 0.15 kg/m^2, a light-to-medium woven).

Measured with the project's drape recipe (``benchmarks/bench_cusick.py``, a 30 cm
specimen on an 18 cm disk, stretch 949 N/m, shear 95 N/m; issue 12): the ends of
the bend range give a Cusick drape coefficient of 22 % (1e-6 N*m, like chiffon or
georgette, 20-30 %) and 82 % (5e-5 N*m, like organdy or a stiff denim, above
80 %), monotonic in between, 6-9 folds; stretch barely changes it (300 and 3000
N/m: 21.8 / 81.4 % and 22.2 / 81.6 %).
"""

from __future__ import annotations

from dataclasses import dataclass

from .params import param


@dataclass(frozen=True)
class Material:
    """Stretch, bend and shear stiffness of the cloth."""

    stretch: float = param(300.0, 3000.0, "N/m", "in-plane stretch stiffness along warp and weft", log=True)
    bend: float = param(1e-6, 5e-5, "N*m", "bending rigidity (chiffon ~1e-6, stiff denim ~5e-5)", log=True)
    shear: float = param(30.0, 300.0, "N/m", "in-plane shear stiffness", log=True)
