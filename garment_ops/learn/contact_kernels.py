"""Warp kernel of :mod:`garment_ops.learn.contact` (a stable module: a kernel defined here
compiles once per warp version and is cached)."""

from __future__ import annotations

import warp as wp


@wp.kernel
def closest_plane_kernel(
    mesh: wp.uint64,
    points: wp.array[wp.vec3],
    max_dist: float,
    centre_y: float,
    # outputs
    dist: wp.array[float],
    normal: wp.array[wp.vec3],
    offset: wp.array[float],
):
    """Signed distance of each point to a closed mesh (negative inside) and the plane
    through its closest surface point, normal to the distance's gradient: ``normal`` (unit,
    outward) and ``offset`` = dot(normal, closest point), so dot(normal, x) - offset is the
    signed distance of x to that plane. Points farther than ``max_dist`` outside get
    ``max_dist`` and a zero normal; points deeper inside are found by two rays (an odd
    number of crossings of a ray: inside) and queried without a bound."""
    tid = wp.tid()
    p = points[tid]
    q = wp.mesh_query_point_sign_normal(mesh, p, max_dist)
    if not q.result:
        dy = wp.where(p[1] < centre_y, -0.99992, 0.99992)
        if wp.mesh_query_ray_count_intersections(mesh, p, wp.vec3(0.0097, dy, 0.0079)) % 2 == 1:
            q = wp.mesh_query_point_sign_normal(mesh, p, 1.0e3)
    if q.result:
        c = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
        d = p - c
        ln = wp.length(d)
        n = wp.mesh_eval_face_normal(mesh, q.face)
        if ln > 1.0e-5:
            n = d * (q.sign / ln)  # the gradient: exact off edges and corners, where face normals are not
        dist[tid] = q.sign * ln
        normal[tid] = n
        offset[tid] = wp.dot(n, c)
    else:
        dist[tid] = max_dist
        normal[tid] = wp.vec3(0.0, 0.0, 0.0)
        offset[tid] = 0.0
