"""Placing the flat panels of a sewn pattern around a body.

Pure numpy/scipy (warp for :func:`push_outside`), no simulator. The method:

1. **Weld** (:func:`garment_ops.drape.sewing.sew`): one simulation vertex per group
   of sewn copies (:class:`~garment_ops.drape.sewing.SewnMesh`).
2. **Frontal layout.** The project's convention puts every panel where it is worn
   as seen from the front (front panels: x = u, z = v; back panels: x = -u,
   z = v). Front-to-front seams (armholes, waistband) therefore already meet;
   front-to-back seams (sides, shoulders, sleeve seams) meet in (x, z).
3. **Depth.** A depth map of the body along y (front and back surfaces, widened
   by a sliding minimum/maximum so the shell clears breasts and shoulder blades)
   gives, at every (x, z), a centre ``yc`` and a half depth ``h`` (plus a gap).
   A garment vertex at geodesic distance ``d`` (along the sewn mesh, in panel
   space) from the nearest front-to-back seam goes to
   ``y = yc -/+ h * sin(pi/2 * min(d / (spread * h), 1))``: seams lie on the
   body's mid-plane, the rest of a panel on a shell just outside the body, with
   a rounded edge between (its slope is bounded, so the placed cloth is
   stretched by at most ~45 % next to a seam). The in-plane coordinates stay those of
   the frontal layout, so the placed cloth is stretched a little around the
   rounded edges; the simulation relaxes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .sewing import SewnMesh
from .sewing import sew, support_vertices, weld_all, weld_output  # noqa: F401 - were here; tests/test_serve.py imports them

@dataclass(frozen=True)
class DepthMap:
    """Front (min y) and back (max y) body surface on an (x, z) grid, metres."""

    x0: float
    z0: float
    cell: float
    front: np.ndarray
    back: np.ndarray

    def lookup(self, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(front, back) y at points (x, z), nearest cell, clamped to the grid."""
        i = np.clip(np.round((x - self.x0) / self.cell).astype(int), 0, self.front.shape[0] - 1)
        k = np.clip(np.round((z - self.z0) / self.cell).astype(int), 0, self.front.shape[1] - 1)
        return self.front[i, k], self.back[i, k]


def depth_map(verts: np.ndarray, *, cell: float = 0.01, widen: float = 0.06, margin: float = 0.4) -> DepthMap:
    """Depth map of a body mesh along y from its vertices (dense enough at ~1 cm).

    Cells without a vertex take the value of the nearest cell that has one;
    ``widen`` (metres) is the window of the sliding minimum (front) / maximum (back).
    """
    v = np.asarray(verts, dtype=np.float64)
    x0, z0 = v[:, 0].min() - margin, v[:, 2].min() - margin
    nx = int(np.ceil((v[:, 0].max() + margin - x0) / cell)) + 1
    nz = int(np.ceil((v[:, 2].max() + margin - z0) / cell)) + 1
    i = np.round((v[:, 0] - x0) / cell).astype(int)
    k = np.round((v[:, 2] - z0) / cell).astype(int)
    front = np.full((nx, nz), np.inf)
    back = np.full((nx, nz), -np.inf)
    np.minimum.at(front, (i, k), v[:, 1])
    np.maximum.at(back, (i, k), v[:, 1])
    hit = np.isfinite(front)
    # fill holes and the outside from the nearest occupied cell
    _, (ii, kk) = ndimage.distance_transform_edt(~hit, return_indices=True)
    front, back = front[ii, kk], back[ii, kk]
    w = max(1, int(round(widen / cell)))
    front = ndimage.minimum_filter(front, size=w, mode="nearest")
    back = ndimage.maximum_filter(back, size=w, mode="nearest")
    return DepthMap(float(x0), float(z0), float(cell), front, back)


def frontal_layout(sample, sewn: SewnMesh, *, falloff: float = 0.08) -> tuple[np.ndarray, float]:
    """World (x, z) of every simulation vertex from the frontal convention, metres.

    Sewn copies rarely sit at exactly the same place in the layout (a gathered
    edge is longer than the edge it is sewn to; front and back may differ by a
    few millimetres). Each group of copies goes to the mean of its copies, the
    gathered side of a seam (side ``a`` of a stitch with ``gather > 1``) not
    counting; every panel follows its seam vertices smoothly (Shepard
    interpolation of their displacement, fading over ``falloff`` metres).

    Returns ``(xz, gap)``: xz (nw, 2); ``gap`` the largest distance (metres)
    between two sewn copies in the raw layout (the seam gap before welding).
    """
    p = np.asarray(sample.placement_cm(), dtype=np.float64)[:, [0, 2]] / 100.0
    n = p.shape[0]
    w = np.ones(n)
    for st in sample.stitches:
        if float(getattr(st, "gather", 1.0)) > 1.0 + 1e-6:
            w[np.asarray(st.a, dtype=np.int64)] = 1e-6
    tgt = np.zeros((sewn.n_sim, 2))
    np.add.at(tgt, sewn.weld, p * w[:, None])
    wsum = np.zeros(sewn.n_sim)
    np.add.at(wsum, sewn.weld, w)
    tgt /= wsum[:, None]
    gap = 0.0
    if len(sewn.seam_pairs):
        gap = float(np.linalg.norm(p[sewn.seam_pairs[:, 0]] - p[sewn.seam_pairs[:, 1]], axis=1).max())
    # smooth displacement field per panel
    delta = tgt[sewn.weld] - p
    seam = np.zeros(n, bool)
    seam[sewn.seam_pairs.reshape(-1)] = True
    vp = np.asarray(sample.mesh.vertex_panel, dtype=np.int64)
    out = p.copy()
    for k in np.unique(vp):
        idx = np.flatnonzero(vp == k)
        src = idx[seam[idx]]
        if src.size == 0:
            continue
        if np.abs(delta[src]).max() < 1e-9:
            continue
        d = np.linalg.norm(p[idx, None, :] - p[None, src, :], axis=2)
        wt = 1.0 / np.maximum(d, 1e-6) ** 2
        interp = (wt @ delta[src]) / wt.sum(axis=1, keepdims=True)
        fade = np.exp(-d.min(axis=1) / falloff)
        out[idx] = p[idx] + interp * fade[:, None]
    out[seam] = tgt[sewn.weld[seam]]
    xz = np.zeros((sewn.n_sim, 2))
    np.add.at(xz, sewn.weld, out)
    xz /= np.bincount(sewn.weld, minlength=sewn.n_sim)[:, None]
    return xz, gap


def seam_distance(sewn: SewnMesh, xz: np.ndarray) -> np.ndarray:
    """Geodesic distance (metres, along mesh edges in the frontal layout) from
    every simulation vertex to the nearest front-to-back seam vertex; inf if none."""
    f = sewn.faces
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=0)
    w = np.linalg.norm(xz[e[:, 0]] - xz[e[:, 1]], axis=1) + 1e-9
    g = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(sewn.n_sim, sewn.n_sim)).tocsr()
    src = np.flatnonzero(sewn.side == 0)
    if src.size == 0:
        return np.full(sewn.n_sim, np.inf)
    return dijkstra(g, directed=False, indices=src, min_only=True)


def place(
    sample,
    sewn: SewnMesh,
    body_verts: np.ndarray,
    *,
    gap: float = 0.015,
    layer: float = 0.015,
    spread: float = 1.5,
    ripple: float = 0.008,
    ripple_wavelength: float = 0.12,
) -> tuple[np.ndarray, float]:
    """Initial 3D positions (nw, 3) metres of the sewn garment around the body,
    and the seam gap before welding (metres). See the module docstring.

    Sleeves overlap the bodice near the armhole in the frontal layout (the flat
    sleeve cap reaches over the shoulder); sleeve vertices off the seams lie
    ``layer`` metres further out so that the two layers do not start inside
    each other. A ripple along y (``ripple`` metres at the lowest point, fading
    to 0 at the top, wavelength ``ripple_wavelength`` along x) seeds folds: a
    flat panel loaded in its own plane by gravity would never buckle, and the
    fold pattern is then what bending stiffness decides."""
    xz, seam_gap = frontal_layout(sample, sewn)
    if sample.measurements is not None:
        xz = _clear_arms(sample, sewn, xz, gap)
    dm = depth_map(body_verts)
    fy, by = dm.lookup(xz[:, 0], xz[:, 1])
    yc = 0.5 * (fy + by)
    h = 0.5 * (by - fy) + gap
    d = seam_distance(sewn, xz)
    t = np.clip(d / (spread * h), 0.0, 1.0)
    prof = np.sin(0.5 * np.pi * t)
    s = sewn.side.astype(np.float64)
    roles = [str(getattr(p, "role", "")) for p in sample.panels]
    vp = np.asarray(sample.mesh.vertex_panel, dtype=np.int64)
    sleeve_t = np.array([r.startswith("sleeve") for r in roles], dtype=bool)[vp]
    sleeve = np.zeros(sewn.n_sim, bool)
    sleeve[sewn.weld[sleeve_t]] = True
    seam_v = np.zeros(sewn.n_sim, bool)
    seam_v[sewn.weld[sewn.seam_pairs.reshape(-1)]] = True
    extra = np.where(sleeve & ~seam_v, layer, 0.0)
    y = yc + s * (h * prof + extra)
    x = np.stack([xz[:, 0], y, xz[:, 1]], axis=1)
    if sample.measurements is not None and sleeve.any():
        x = _wrap_sleeves(sample, sewn, x, xz, sleeve_t, layer)
    if sample.garment_type == "skirt":
        x = _wrap_rows(sewn, x, xz, dm, gap)
    if ripple > 0.0:
        # seed folds: a flat layout hangs in its own plane and never buckles
        z = x[:, 2]
        w = np.clip((z.max() - z) / max(float(np.ptp(z)), 1e-6), 0.0, 1.0)
        w[sleeve] = 0.0  # sleeves sit close round the arms
        x[:, 1] += ripple * w * np.sin(2.0 * np.pi * x[:, 0] / ripple_wavelength)
    return x, seam_gap


def _wrap_rows(sewn: SewnMesh, x: np.ndarray, xz: np.ndarray, dm: DepthMap, gap: float, aspect: float = 0.75) -> np.ndarray:
    """A skirt as a cone of horizontal rows round the body.

    At every height the front panel runs from the right side seam to the left
    one; front and back together go once round an ellipse of depth/width ratio
    ``aspect`` whose perimeter is the garment's width there, centred on the
    body. A flared hem thus starts as a wide cone around the legs (which must
    fall into folds) instead of flat wings at the sides. Rows narrower than the
    body plus ``gap`` are widened to clear it.
    """
    out = x.copy()
    seam = sewn.side == 0
    if seam.sum() < 4:
        return out
    zl = xz[seam & (xz[:, 0] > 0), :]
    zr = xz[seam & (xz[:, 0] < 0), :]
    if len(zl) < 2 or len(zr) < 2:
        return out
    zl = zl[np.argsort(zl[:, 1])]
    zr = zr[np.argsort(zr[:, 1])]
    z = xz[:, 1]
    xl = np.interp(z, zl[:, 1], zl[:, 0])
    xr = np.interp(z, zr[:, 1], zr[:, 0])
    width = np.maximum(xl - xr, 1e-3)  # front half-perimeter at this height
    # Ramanujan: half perimeter of an ellipse (a, aspect * a) = a * c
    b_ = aspect
    hh = ((1 - b_) / (1 + b_)) ** 2
    c = 0.5 * np.pi * (1 + b_) * (1 + 3 * hh / (10 + np.sqrt(4 - 3 * hh)))
    a = width / c
    fy, by = dm.lookup(np.zeros_like(z), z)
    fy2, by2 = dm.lookup(xl * 0.5, z)
    fy3, by3 = dm.lookup(xr * 0.5, z)
    front = np.minimum(np.minimum(fy, fy2), fy3)
    back = np.maximum(np.maximum(by, by2), by3)
    yc = 0.5 * (front + back)
    half_depth = 0.5 * (back - front) + gap
    a = np.maximum(a, half_depth / aspect)
    t = np.clip((xz[:, 0] - xr) / width, 0.0, 1.0)  # 0 right seam .. 1 left seam
    side = sewn.side.astype(np.float64)
    # front: angle from pi (right, -x) down through -pi/2 (front, -y) to 0 (left)
    ang = np.where(side > 0, np.pi + np.pi * t, np.pi - np.pi * t)
    ang = np.where(side == 0, np.where(xz[:, 0] > 0, 0.0, np.pi), ang)
    ex = a * np.cos(ang)
    ey = -np.abs(aspect * a * np.sin(ang)) * np.where(side > 0, -1.0, 1.0)
    ey = np.where(side == 0, 0.0, ey)
    out[:, 0] = ex
    out[:, 1] = yc + ey
    return out


def _clear_arms(sample, sewn: SewnMesh, xz: np.ndarray, gap: float) -> np.ndarray:
    """Move bodice vertices off the arms in the frontal layout.

    A loose bodice (a dropped shoulder) reaches over the A-pose arm in the
    layout; its armpit would start on or in the arm, on the wrong side of the
    sleeve it is sewn to. Non-sleeve vertices beyond the shoulder joint are
    pushed away from the arm bone (in x, z) by the monotone radial map
    ``r -> r + R exp(-r / R)``, ``R`` the arm radius plus ``gap``: points on the
    bone move out to ``R``, far points do not move, the order of points along
    any ray is kept (no triangle flips except across the bone line itself).
    """
    m = sample.measurements
    roles = [str(getattr(p, "role", "")) for p in sample.panels]
    vp = np.asarray(sample.mesh.vertex_panel, dtype=np.int64)
    sleeve_t = np.array([r.startswith("sleeve") for r in roles], dtype=bool)[vp]
    sleeve = np.zeros(sewn.n_sim, bool)
    sleeve[sewn.weld[sleeve_t]] = True
    R = float(m.upper_arm_cm) / (2.0 * np.pi) / 100.0 + gap
    bone_l = np.array([m.shoulder_joint_cm, m.elbow_joint_cm, m.wrist_joint_cm], dtype=np.float64)[:, [0, 2]] / 100.0
    out = xz.copy()
    for sgn in (1.0, -1.0):
        bone = bone_l * np.array([sgn * np.sign(bone_l[0, 0] or 1.0), 1.0])
        idx = np.flatnonzero(~sleeve & (sgn * xz[:, 0] > abs(bone[0, 0])))
        if idx.size == 0:
            continue
        p = xz[idx]
        best = np.full(len(idx), np.inf)
        foot = np.zeros_like(p)
        for a, b in zip(bone[:-1], bone[1:]):
            ab = b - a
            t = np.clip(((p - a) @ ab) / float(ab @ ab), 0.0, 1.0)
            f = a + t[:, None] * ab
            d = np.linalg.norm(p - f, axis=1)
            upd = d < best
            best[upd] = d[upd]
            foot[upd] = f[upd]
        r = best
        direction = (p - foot) / np.maximum(r, 1e-9)[:, None]
        # points on the bone itself: push down (towards the armpit side)
        on = r < 1e-6
        direction[on] = np.array([0.0, -1.0])
        new_r = r + R * np.exp(-r / R)
        out[idx] = foot + direction * new_r[:, None]
    return out


def _wrap_sleeves(sample, sewn: SewnMesh, x: np.ndarray, xz: np.ndarray, sleeve_t: np.ndarray, layer: float) -> np.ndarray:
    """Sleeve panels as tubes around the arm bone (shoulder -> elbow -> wrist).

    A sleeve half's layout runs along the arm in the frontal view, between its
    top and underarm seams. Each sleeve vertex gets the arm parameter ``t`` of
    its closest point on the bone (in the frontal view, clamped to the bone) and
    its signed offset ``o`` across the bone; between the underarm offset
    ``o_under(t)`` and the top offset ``o_top(t)`` (read off the seam vertices)
    the front half goes round the front of a circle of circumference
    ``2 (o_top - o_under)`` about the bone, the back half round the back.
    """
    m = sample.measurements
    bone_l = np.array([m.shoulder_joint_cm, m.elbow_joint_cm, m.wrist_joint_cm], dtype=np.float64) / 100.0
    out = x.copy()
    vp = np.asarray(sample.mesh.vertex_panel, dtype=np.int64)
    for sgn in (1.0, -1.0):
        bone = bone_l * np.array([sgn * np.sign(bone_l[0, 0] or 1.0), 1.0, 1.0])
        sel_t = sleeve_t & (sgn * np.asarray(sample.placement_cm())[:, 0] > 0)
        sel = np.zeros(sewn.n_sim, bool)
        sel[sewn.weld[sel_t]] = True
        idx = np.flatnonzero(sel)
        if idx.size == 0:
            continue
        b2 = bone[:, [0, 2]]
        seg = np.diff(b2, axis=0)
        seglen = np.linalg.norm(seg, axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seglen)])
        def project(pts):
            best = np.full(len(pts), np.inf)
            t_arc = np.zeros(len(pts))
            off = np.zeros(len(pts))
            for k in range(len(seg)):
                u = seg[k] / seglen[k]
                nrm = np.array([-u[1], u[0]])
                if nrm[1] < 0:  # the normal points up (towards the top seam)
                    nrm = -nrm
                rel = pts - b2[k]
                # the bone goes on past the shoulder (sleeve caps) and the wrist
                lo = -np.inf if k == 0 else 0.0
                hi = np.inf if k == len(seg) - 1 else seglen[k]
                tt = np.clip(rel @ u, lo, hi)
                dist = np.linalg.norm(rel - tt[:, None] * u[None, :], axis=1)
                upd = dist < best
                best[upd] = dist[upd]
                t_arc[upd] = cum[k] + tt[upd]
                off[upd] = (rel @ nrm)[upd]
            return t_arc, off

        t_arc, off = project(xz[idx])
        # slide the sleeve along the arm so that its cap lies where the armhole
        # it is sewn to lies (the layout may put the cap over the bodice)
        sp = sewn.weld[sewn.spring_pairs] if len(sewn.spring_pairs) else np.zeros((0, 2), np.int64)
        mine = sel[sp[:, 0]] ^ sel[sp[:, 1]] if len(sp) else np.zeros(0, bool)
        if np.any(mine):
            inner = np.where(sel[sp[mine, 0]], sp[mine, 0], sp[mine, 1])
            outer = np.where(sel[sp[mine, 0]], sp[mine, 1], sp[mine, 0])
            t_in, _ = project(xz[inner])
            t_out, _ = project(xz[outer])
            shift = float(np.median(t_out - t_in))
            t_arc = t_arc + max(shift, 0.0)
        # seam offsets along the arm: top seam (largest offsets), underarm (smallest)
        on_seam = sewn.side[idx] == 0
        if on_seam.sum() < 4:
            continue
        ts, os_ = t_arc[on_seam], off[on_seam]
        top = os_ >= np.median(os_)
        order_t = np.argsort(ts[top])
        order_u = np.argsort(ts[~top])
        o_top = np.interp(t_arc, ts[top][order_t], os_[top][order_t])
        o_under = np.interp(t_arc, ts[~top][order_u], os_[~top][order_u])
        width = np.maximum(o_top - o_under, 1e-3)
        radius = width / np.pi + layer
        phi = np.pi * np.clip((off - o_under) / width, 0.0, 1.0) - 0.5 * np.pi  # -pi/2 under .. +pi/2 top
        # bone point and in-plane normal in 3D
        k = np.clip(np.searchsorted(cum, t_arc, side="right") - 1, 0, len(seg) - 1)
        frac = (t_arc - cum[k]) / seglen[k]
        frac = np.where((k == 0) & (frac < 0), frac, np.where((k == len(seg) - 1) & (frac > 1), frac, np.clip(frac, 0.0, 1.0)))
        centre = bone[k] + frac[:, None] * (bone[k + 1] - bone[k])
        u3 = np.zeros((len(idx), 3))
        u3[:, 0], u3[:, 2] = seg[k, 0] / seglen[k], seg[k, 1] / seglen[k]
        n3 = np.stack([-u3[:, 2], np.zeros(len(idx)), u3[:, 0]], axis=1)
        n3 *= np.where(n3[:, 2:3] < 0, -1.0, 1.0)
        side = sewn.side[idx].astype(np.float64)
        # seam vertices (side 0) sit on the circle's top / bottom
        yv = np.where(side == 0, 0.0, side) * np.cos(phi) * radius
        out[idx] = centre + (np.sin(phi) * radius)[:, None] * n3 + yv[:, None] * np.array([0.0, 1.0, 0.0])
    return out


def push_outside(points: np.ndarray, verts: np.ndarray, faces: np.ndarray, clearance: float,
                 device: str = "cpu") -> np.ndarray:
    """Points (n, 3) moved ``clearance`` metres outside a closed mesh where they
    start inside it or closer than that (a safety net of the placement), on Warp ``device``."""
    import warp as wp

    from .kernels import push_outside_kernel

    mesh = wp.Mesh(
        points=wp.array(np.asarray(verts, np.float32), dtype=wp.vec3, device=device),
        indices=wp.array(np.asarray(faces, np.int32).reshape(-1), dtype=wp.int32, device=device),
        support_winding_number=True,
    )
    pts = wp.array(np.asarray(points, np.float32), dtype=wp.vec3, device=device)
    out = wp.zeros(len(points), dtype=wp.vec3, device=device)
    wp.launch(push_outside_kernel, dim=len(points), inputs=[mesh.id, pts, float(clearance), 1.0], outputs=[out], device=device)
    return out.numpy().astype(np.float64)
