"""Builder: (sewn garment, body collision mesh, stiffness) -> a Newton model.

A pure function of its inputs (no solver, no state): the simulation skeleton of
Newton is builder -> model -> states -> solver, and the loop lives in
:mod:`garment_ops.drape.draper`.
"""

from __future__ import annotations

import numpy as np

from .placement import SewnMesh
from .stiffness import Style3DStiffness


def build_model(
    sewn: SewnMesh,
    x0: np.ndarray,
    body_verts: np.ndarray,
    body_faces: np.ndarray,
    stiffness: Style3DStiffness,
    *,
    particle_radius: float = 0.004,
    contact_ke: float = 1.0e3,
    contact_kd: float = 1.0e-2,
    contact_mu: float = 0.5,
    gravity: float = -9.81,
):
    """A finalized Newton model (CPU) of the garment on a static body.

    ``x0``: (nw, 3) metres, initial positions of the simulation vertices;
    ``body_verts``: (k, 3) metres and ``body_faces``: (f, 3) int, the collision
    body (watertight, outward normals).
    """
    import newton
    import warp as wp
    from newton.solvers import SolverStyle3D, style3d

    builder = newton.ModelBuilder(up_axis=newton.Axis.Z, gravity=(0.0, 0.0, gravity))
    SolverStyle3D.register_custom_attributes(builder)
    style3d.add_cloth_mesh(
        builder,
        pos=wp.vec3(0.0, 0.0, 0.0),
        rot=wp.quat_identity(),
        vel=wp.vec3(0.0, 0.0, 0.0),
        vertices=np.asarray(x0, dtype=np.float64),
        indices=sewn.faces.reshape(-1).tolist(),
        panel_verts=sewn.rest_m,
        panel_indices=sewn.template_faces.reshape(-1).tolist(),
        density=stiffness.density,
        tri_aniso_ke=wp.vec3(*stiffness.tri_aniso_ke),
        edge_aniso_ke=wp.vec3(*stiffness.edge_aniso_ke),
        particle_radius=particle_radius,
    )
    cfg = newton.ModelBuilder.ShapeConfig(ke=contact_ke, kd=contact_kd, mu=contact_mu)
    builder.add_shape_mesh(
        body=-1,
        mesh=newton.Mesh(np.asarray(body_verts, np.float32), np.asarray(body_faces, np.int32).reshape(-1), compute_inertia=False),
        cfg=cfg,
    )
    model = builder.finalize(device="cpu")
    model.soft_contact_ke = contact_ke
    model.soft_contact_kd = contact_kd
    model.soft_contact_mu = contact_mu
    return model
