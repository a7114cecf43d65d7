"""Cloth-vs-body contacts without Newton's rigid collision stages.

A drape has one static collision shape, the body mesh (a ``newton.Mesh`` with
``body=-1`` at the identity, :func:`~garment_ops.drape.builder.build_model`),
and SolverStyle3D reads only the soft (particle-vs-shape) part of
``newton.Contacts``. ``newton.CollisionPipeline`` builds and runs, every call,
the rigid shape AABBs, broad phase and narrow phase as well (over half of its
time on a coarse skirt, nothing of it used here); :class:`BodyContacts` runs one
kernel of its own instead: each particle's closest point on the body mesh within
``radius + gap`` metres, signed the way Newton signs a watertight (parity) or
open (normal) mesh, written into the same ``Contacts`` arrays
(``soft_contact_count``, ``_particle``, ``_shape``, ``_body_pos``,
``_body_vel``, ``_normal``), so the solver's contact force is unchanged.

Warp and Newton are imported by the methods; importing this module imports
only numpy.
"""

from __future__ import annotations

import numpy as np

_KERNEL = None


def _kernel():
    """The particle-vs-body-mesh contact kernel (made on first use)."""
    global _KERNEL
    if _KERNEL is not None:
        return _KERNEL
    import warp as wp

    @wp.kernel
    def body_contact_kernel(
        particle_q: wp.array(dtype=wp.vec3),
        particle_radius: wp.array(dtype=float),
        mesh: wp.uint64,
        parity: int,
        gap: float,
        contact_max: int,
        # outputs
        count: wp.array(dtype=int),
        contact_particle: wp.array(dtype=int),
        contact_shape: wp.array(dtype=int),
        contact_body_pos: wp.array(dtype=wp.vec3),
        contact_body_vel: wp.array(dtype=wp.vec3),
        contact_normal: wp.array(dtype=wp.vec3),
    ):
        i = wp.tid()
        x = particle_q[i]
        reach = gap + particle_radius[i]
        sign = float(0.0)
        face = int(0)
        u = float(0.0)
        v = float(0.0)
        found = bool(False)
        if parity != 0:
            hit = wp.mesh_query_point_sign_parity(mesh, x, reach)
            found = hit.result
            sign = hit.sign
            face = hit.face
            u = hit.u
            v = hit.v
        else:
            hit_n = wp.mesh_query_point_sign_normal(mesh, x, reach)
            found = hit_n.result
            sign = hit_n.sign
            face = hit_n.face
            u = hit_n.u
            v = hit_n.v
        if not found:
            return
        p = wp.mesh_eval_position(mesh, face, u, v)
        off = x - p
        dist = wp.length(off) * sign
        if dist >= reach:
            return
        n = wp.normalize(off) * sign
        k = wp.atomic_add(count, 0, 1)
        if k < contact_max:
            contact_particle[k] = i
            contact_shape[k] = 0
            contact_body_pos[k] = x - n * dist  # the surface point, rounded as the pipeline rounds it
            contact_body_vel[k] = wp.vec3(0.0)
            contact_normal[k] = n

    _KERNEL = body_contact_kernel
    return _KERNEL


class BodyContacts:
    """Soft contacts of a model's particles with its one static body mesh.

    Stands in for ``newton.CollisionPipeline`` in the drape loop: the same
    ``contacts()`` and ``collide(state, contacts)`` calls. ``gap``: metres of
    detection distance beyond the particle radius (the pipeline's
    ``soft_contact_gap``)."""

    def __init__(self, model, gap: float):
        import newton

        if model.shape_count != 1:
            raise ValueError(f"BodyContacts needs exactly one collision shape, the model has {model.shape_count}")
        kind = int(model.shape_type.numpy()[0])
        if kind != int(newton.GeoType.MESH):
            raise ValueError(f"BodyContacts needs a mesh shape, got shape type {kind}")
        if int(model.shape_body.numpy()[0]) != -1:
            raise ValueError("BodyContacts needs a static shape (body -1)")
        xf = model.shape_transform.numpy()[0]
        if not (np.allclose(xf, [0, 0, 0, 0, 0, 0, 1]) and np.allclose(model.shape_scale.numpy()[0], 1.0)):
            raise ValueError("BodyContacts needs the body mesh at the identity transform and unit scale")
        if model.shape_margin.numpy().size and float(model.shape_margin.numpy()[0]) != 0.0:
            raise ValueError("BodyContacts does not model a shape margin")
        from newton._src.geometry.flags import MeshProperties  # the watertight flag, as Newton reads it

        self.model = model
        self.gap = float(gap)
        self.mesh_id = int(model.shape_source_ptr.numpy()[0])
        self.parity = int(bool(int(model._shape_mesh_properties.numpy()[0]) & int(MeshProperties.WATERTIGHT)))
        self.soft_contact_max = model.particle_count

    def contacts(self):
        """A ``newton.Contacts`` with room for one contact per particle and no rigid contacts."""
        import newton

        return newton.Contacts(0, self.soft_contact_max, device=self.model.device)

    def collide(self, state, contacts) -> None:
        """Fill ``contacts``' soft-contact arrays for the positions of ``state``."""
        import warp as wp

        contacts.soft_contact_count.zero_()
        wp.launch(
            _kernel(), dim=self.model.particle_count,
            inputs=[state.particle_q, self.model.particle_radius, self.mesh_id, self.parity, self.gap,
                    contacts.soft_contact_max],
            outputs=[contacts.soft_contact_count, contacts.soft_contact_particle, contacts.soft_contact_shape,
                     contacts.soft_contact_body_pos, contacts.soft_contact_body_vel, contacts.soft_contact_normal],
            device=self.model.device,
        )
