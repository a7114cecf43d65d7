"""From a :class:`~garment_ops.patterns.material.Material` to Style3D's stiffness.

Style3D (``newton.solvers.style3d.add_cloth_mesh``) takes

- ``tri_aniso_ke = (k_weft, k_warp, k_shear)`` in N/m: the in-plane energy per
  rest area is ``k_weft (|F_u| - 1)^2 + k_warp (|F_v| - 1)^2 + k_shear (...)``
  (``F_u``, ``F_v`` the columns of the deformation gradient against the panel
  frame), i.e. a membrane stiffness, force per unit width per unit strain.
  We set ``k_weft = k_warp = Material.stretch`` (panels are cut with the grain
  along v; weft and warp are not told apart by our material) and
  ``k_shear = Material.shear``.
- ``edge_aniso_ke = (k, k, k)``: a dihedral bending stiffness per edge. Measured
  here (NOTES.md, Cusick and cantilever tests on Newton 1.8): a bending rigidity
  ``B`` (N*m, moment per unit width per unit curvature) corresponds to
  ``k = B / 3.2`` for near-developable folds. So ``k = Material.bend / 3.2``.

Areal density is fixed (:data:`DENSITY`, kg/m^2, a mid-weight dress fabric); the
material's three numbers are stiffnesses only.
"""

from __future__ import annotations

from dataclasses import dataclass

DENSITY = 0.15
"""Areal density of the cloth, kg/m^2 (apparel fabrics: ~0.05-0.3)."""

BEND_RIGIDITY_PER_KE = 3.2
"""Bending rigidity (N*m) produced by ``edge_aniso_ke = 1`` (NOTES.md)."""


@dataclass(frozen=True)
class Style3DStiffness:
    """Per-mesh Style3D parameters derived from a material."""

    tri_aniso_ke: tuple[float, float, float]
    """(weft, warp, shear), N/m."""
    edge_aniso_ke: tuple[float, float, float]
    """Bending stiffness per edge (three directions, equal)."""
    density: float
    """kg/m^2."""


def style3d_stiffness(material) -> Style3DStiffness:
    """Map ``material`` (stretch N/m, bend N*m, shear N/m) to Style3D's parameters."""
    k = float(material.bend) / BEND_RIGIDITY_PER_KE
    return Style3DStiffness(
        tri_aniso_ke=(float(material.stretch), float(material.stretch), float(material.shear)),
        edge_aniso_ke=(k, k, k),
        density=DENSITY,
    )
