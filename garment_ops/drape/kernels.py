"""Warp kernels for the quality figures of a drape (a stable module: kernels
defined here compile once per warp version and are cached)."""

from __future__ import annotations

import warp as wp


@wp.kernel
def signed_distance_kernel(
    mesh: wp.uint64,
    points: wp.array[wp.vec3],
    max_dist: float,
    # outputs
    dist: wp.array[float],
):
    """Signed distance of each point to a closed mesh: negative inside."""
    tid = wp.tid()
    p = points[tid]
    q = wp.mesh_query_point_sign_normal(mesh, p, max_dist)
    if q.result:
        c = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
        dist[tid] = q.sign * wp.length(p - c)
    else:
        dist[tid] = max_dist


@wp.func
def _segment_hits_triangle(p: wp.vec3, q: wp.vec3, a: wp.vec3, b: wp.vec3, c: wp.vec3) -> bool:
    # Moller-Trumbore on the segment p->q
    d = q - p
    e1 = b - a
    e2 = c - a
    h = wp.cross(d, e2)
    det = wp.dot(e1, h)
    if wp.abs(det) < 1.0e-14:
        return False
    inv = 1.0 / det
    s = p - a
    u = inv * wp.dot(s, h)
    if u < 0.0 or u > 1.0:
        return False
    qq = wp.cross(s, e1)
    v = inv * wp.dot(d, qq)
    if v < 0.0 or u + v > 1.0:
        return False
    t = inv * wp.dot(e2, qq)
    return t > 0.0 and t < 1.0


@wp.kernel
def edge_triangle_intersections_kernel(
    mesh: wp.uint64,
    points: wp.array[wp.vec3],
    tris: wp.array2d[int],
    edges: wp.array2d[int],
    # outputs
    hits: wp.array[int],
):
    """For each edge, the number of triangles (not sharing a vertex with it)
    that the edge crosses: a cloth self-intersection."""
    tid = wp.tid()
    i = edges[tid, 0]
    j = edges[tid, 1]
    p = points[i]
    q = points[j]
    lo = wp.min(p, q)
    hi = wp.max(p, q)
    query = wp.mesh_query_aabb(mesh, lo, hi)
    f = int(0)
    n = int(0)
    while wp.mesh_query_aabb_next(query, f):
        a = tris[f, 0]
        b = tris[f, 1]
        c = tris[f, 2]
        if a == i or a == j or b == i or b == j or c == i or c == j:
            continue
        if _segment_hits_triangle(p, q, points[a], points[b], points[c]):
            n += 1
    hits[tid] = n


@wp.kernel
def seam_spring_kernel(
    q: wp.array[wp.vec3],
    qd: wp.array[wp.vec3],
    pairs: wp.array2d[int],
    rest: wp.array[float],
    ke: wp.array[float],
    kd: wp.array[float],
    # outputs
    f: wp.array[wp.vec3],
):
    """Sewing springs between seam copies (explicit forces). The rest length
    shrinks to zero during the simulation, so a far seam closes at a bounded
    speed and a closed one holds with the full stiffness."""
    tid = wp.tid()
    i = pairs[tid, 0]
    j = pairs[tid, 1]
    d = q[j] - q[i]
    dist = wp.length(d)
    force = kd[tid] * (qd[j] - qd[i])
    if dist > rest[tid] and dist > 1.0e-9:
        force = force + ke[tid] * (dist - rest[tid]) * (d / dist)
    wp.atomic_add(f, i, force)
    wp.atomic_sub(f, j, force)


@wp.kernel
def push_outside_kernel(
    mesh: wp.uint64,
    points: wp.array[wp.vec3],
    clearance: float,
    max_dist: float,
    # outputs
    out: wp.array[wp.vec3],
):
    """Move points that are inside a closed mesh, or closer than ``clearance``
    to it, along the normal of the closest face until ``clearance`` outside
    (points stay distinct: no two are snapped onto the same surface point)."""
    tid = wp.tid()
    p = points[tid]
    out[tid] = p
    q = wp.mesh_query_point_sign_normal(mesh, p, max_dist)
    if q.result:
        c = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
        d = p - c
        dist = wp.length(d)
        if q.sign < 0.0 or dist < clearance:
            n = wp.mesh_eval_face_normal(mesh, q.face)
            sd = q.sign * dist
            out[tid] = p + n * (clearance - sd)


@wp.kernel
def hold_kernel(
    ids: wp.array[int],
    pos: wp.array[wp.vec3],
    particle_q: wp.array[wp.vec3],
    particle_qd: wp.array[wp.vec3],
):
    """Put held vertices ``ids`` back at ``pos`` (metres) with zero velocity."""
    i = wp.tid()
    particle_q[ids[i]] = pos[i]
    particle_qd[ids[i]] = wp.vec3(0.0, 0.0, 0.0)
