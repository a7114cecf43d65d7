"""A drape phase's material changed in place, instead of a new model.

The drape's phases (soft fall, real material, relax, real again) differ only
in the cloth's stiffness. Rebuilding the Newton model for each (~0.5 s of
Python per build on a default skirt) is replaced by :func:`set_material`: the
stiffness arrays the solver reads (``style3d.tri_aniso_ke`` per triangle,
``edge_bending_properties[:, 0]`` and ``style3d.aniso_ke`` per edge) are
rewritten and SolverStyle3D's fixed projective-dynamics matrix, which is
assembled from them once in its constructor, is assembled again
(``SolverStyle3D._precompute``, ~25 ms). What a rebuild also did is kept: the
phase starts at rest (velocities zeroed) with the self-collision BVH rebuilt at
the current positions. Masses (density) and the topology do not change.

Warp is imported by the function; importing this module imports only numpy.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np

from .stiffness import Style3DStiffness


def set_material(model, solver, stiffness: Style3DStiffness, states) -> None:
    """Give ``model``/``solver`` the stiffness ``stiffness`` (built with
    :func:`~garment_ops.drape.builder.build_model`'s uniform per-mesh values) and
    zero the velocities of ``states`` (the [current, spare] states)."""
    import warp as wp

    tri = np.tile(np.asarray(stiffness.tri_aniso_ke, np.float32), (model.tri_count, 1))
    model.style3d.tri_aniso_ke.assign(tri)
    if model.edge_count:
        # Style3D's edge stiffness is linear in the (equal) per-direction bending
        # values times a per-edge geometric factor: scale it by their ratio
        old = model.style3d.aniso_ke.numpy()
        new = np.asarray(stiffness.edge_aniso_ke, np.float64)
        if not np.allclose(new, new[0]) or not np.allclose(old, old[:, :1]):
            raise ValueError("set_material needs equal bending stiffness in the three directions")
        k_old = old[:, 0].astype(np.float64)
        if not np.all(np.float32(new[0]) == old[:, 0]):  # the soft and relax phases keep the bending
            if np.any(k_old <= 0.0):
                raise ValueError("set_material cannot rescale a zero bending stiffness")
            props = model.edge_bending_properties.numpy()
            props[:, 0] = (props[:, 0] * (new[0] / k_old)).astype(np.float32)
            model.edge_bending_properties.assign(props)
            model.style3d.aniso_ke.assign(np.tile(new.astype(np.float32), (model.edge_count, 1)))
    with contextlib.redirect_stdout(io.StringIO()):  # "precompute() took ..."
        solver._precompute(model)
    for st in states:
        st.particle_qd.zero_()
    if solver.collision is not None:
        solver.collision.rebuild_bvh(states[0].particle_q)
        if hasattr(solver.collision, "restart"):
            solver.collision.restart()
    wp.synchronize_device(model.device)
