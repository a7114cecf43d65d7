"""Builder: (sewn garment, body collision mesh, stiffness) -> a Newton model.

A pure function of its inputs (no solver, no state): the simulation skeleton of
Newton is builder -> model -> states -> solver, and the loop lives in
:mod:`garment_ops.drape.draper`.
"""

from __future__ import annotations

import numpy as np

from .sewing import SewnMesh
from .stiffness import Style3DStiffness


def simulation_faces(sewn: SewnMesh, x0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(simulation faces, matching template faces) without the triangles that
    welding collapsed (two corners in one weld group) or duplicated, that are
    degenerate at the initial positions ``x0`` (Newton would drop them and lose
    count of edges), and without triangles that would make an edge shared by
    more than two."""
    f = sewn.faces.astype(np.int64)
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    if x0 is not None:
        area2 = np.linalg.norm(np.cross(x0[f[:, 1]] - x0[f[:, 0]], x0[f[:, 2]] - x0[f[:, 0]]), axis=1)
        ok &= area2 > 1e-12
    key = np.sort(f, axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    uniq = np.zeros(len(f), bool)
    uniq[first] = True
    ok &= uniq
    # keep at most two triangles per edge (first come, first kept)
    count: dict = {}
    for i in np.flatnonzero(ok):
        a, b, c = key[i]
        edges = ((a, b), (b, c), (a, c))
        if any(count.get(e, 0) >= 2 for e in edges):
            ok[i] = False
            continue
        for e in edges:
            count[e] = count.get(e, 0) + 1
    return f[ok].astype(np.int32), sewn.template_faces[ok].astype(np.int32)


def separate_coincident(sewn: SewnMesh, x0: np.ndarray, eps: float = 3e-4) -> np.ndarray:
    """Nudge the corners of triangles that are degenerate at ``x0`` (coincident
    or collinear corners, e.g. from clamping in the placement) by a fixed,
    deterministic sub-millimetre offset, so that Newton keeps every triangle."""
    f = sewn.faces.astype(np.int64)
    x = x0.copy()
    for _ in range(3):
        area2 = np.linalg.norm(np.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]]), axis=1)
        bad = np.unique(f[area2 <= 1e-10].reshape(-1))
        if bad.size == 0:
            break
        i = bad.astype(np.float64)
        x[bad] += eps * np.stack([np.sin(1.3 * i), np.cos(0.7 * i), np.sin(2.1 * i + 0.5)], axis=1)
    return x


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
    device: str = "cpu",
):
    """A finalized Newton model of the garment on a static body, on Warp ``device`` ("cpu", "cuda").

    ``x0``: (nw, 3) metres, initial positions of the simulation vertices;
    ``body_verts``: (k, 3) metres and ``body_faces``: (f, 3) int, the collision
    body (watertight, outward normals).
    """
    import newton
    import warp as wp
    from newton.solvers import SolverStyle3D, style3d

    x0 = separate_coincident(sewn, np.asarray(x0, dtype=np.float64))
    faces, tfaces = simulation_faces(sewn, x0)
    builder = newton.ModelBuilder(up_axis=newton.Axis.Z, gravity=(0.0, 0.0, gravity))
    SolverStyle3D.register_custom_attributes(builder)
    style3d.add_cloth_mesh(
        builder,
        pos=wp.vec3(0.0, 0.0, 0.0),
        rot=wp.quat_identity(),
        vel=wp.vec3(0.0, 0.0, 0.0),
        vertices=np.asarray(x0, dtype=np.float64),
        indices=faces.reshape(-1).tolist(),
        panel_verts=sewn.rest_m,
        panel_indices=tfaces.reshape(-1).tolist(),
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
    model = builder.finalize(device=device)
    model.soft_contact_ke = contact_ke
    model.soft_contact_kd = contact_kd
    model.soft_contact_mu = contact_mu
    return model
