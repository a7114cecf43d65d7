"""Hidden-line removal: a numpy z-buffer and a visibility test for line samples.

The z-buffer is rasterised at a higher resolution than the output image. A line
sample is visible when it is not behind the front-most surface at its pixel,
or when that front-most face shares a vertex with the sample's own face: near
silhouettes a pure depth test would hide half of each contour on a coarse mesh
(the front-most face there is a neighbour tilted towards the eye).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ZBuffer", "rasterize_depth", "visible"]


@dataclass(frozen=True)
class ZBuffer:
    """depth: (h, w) float64, +inf where empty; face: (h, w) int64, -1 where empty.

    Pixel (row i, col j) covers [j, j+1) x [i, i+1) in image coordinates.
    """

    depth: np.ndarray
    face: np.ndarray


def rasterize_depth(xy: np.ndarray, depth: np.ndarray, faces: np.ndarray, shape: tuple[int, int]) -> ZBuffer:
    """Rasterise triangles, keeping the smallest depth per pixel centre.

    xy: (n, 2) float vertex positions in pixels (col, row); depth: (n,), smaller
    is nearer; faces: (m, 3). Both windings are drawn (two-sided surfaces).
    """
    h, w = shape
    p = xy[faces]  # (m, 3, 2)
    x0, y0 = p[:, 0, 0], p[:, 0, 1]
    x1, y1 = p[:, 1, 0], p[:, 1, 1]
    x2, y2 = p[:, 2, 0], p[:, 2, 1]
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    cmin = np.ceil(p[..., 0].min(axis=1) - 0.5).astype(np.int64)
    cmax = np.floor(p[..., 0].max(axis=1) - 0.5).astype(np.int64)
    rmin = np.ceil(p[..., 1].min(axis=1) - 0.5).astype(np.int64)
    rmax = np.floor(p[..., 1].max(axis=1) - 0.5).astype(np.int64)
    cmin, rmin = np.maximum(cmin, 0), np.maximum(rmin, 0)
    cmax, rmax = np.minimum(cmax, w - 1), np.minimum(rmax, h - 1)
    bw = cmax - cmin + 1
    bh = rmax - rmin + 1
    ok = (bw > 0) & (bh > 0) & (np.abs(area) > 1e-12)
    tri = np.flatnonzero(ok)
    zbuf = np.full(h * w, np.inf)
    fbuf = np.full(h * w, -1, dtype=np.int64)
    if len(tri) == 0:
        return ZBuffer(zbuf.reshape(h, w), fbuf.reshape(h, w))
    # Plane equations per triangle: l0, l1 and depth as a*x + b*y + c at pixel centres.
    inv = 1.0 / area[tri]
    X0, Y0, X1, Y1, X2, Y2 = x0[tri], y0[tri], x1[tri], y1[tri], x2[tri], y2[tri]
    d = depth[faces[tri]]
    a0, b0 = (Y1 - Y2) * inv, (X2 - X1) * inv
    c0 = (X1 * Y2 - X2 * Y1) * inv
    a1, b1 = (Y2 - Y0) * inv, (X0 - X2) * inv
    c1 = (X2 * Y0 - X0 * Y2) * inv
    # l2 = 1 - l0 - l1; depth = d2 + l0 (d0 - d2) + l1 (d1 - d2)
    dz0, dz1 = d[:, 0] - d[:, 2], d[:, 1] - d[:, 2]
    az, bz = a0 * dz0 + a1 * dz1, b0 * dz0 + b1 * dz1
    cz = d[:, 2] + c0 * dz0 + c1 * dz1
    coef = np.stack([a0, b0, c0, a1, b1, c1, az, bz, cz], axis=1).astype(np.float32)
    bw, bh = bw[tri], bh[tri]
    cnt = bw * bh
    total = int(cnt.sum())
    k = np.repeat(np.arange(len(tri), dtype=np.int32), cnt)
    offs = np.repeat((np.cumsum(cnt) - cnt).astype(np.int32), cnt)
    local = np.arange(total, dtype=np.int32) - offs
    bwr = bw.astype(np.int32)[k]
    col = cmin.astype(np.int32)[tri][k] + local % bwr
    row = rmin.astype(np.int32)[tri][k] + local // bwr
    px = col.astype(np.float32) + np.float32(0.5)
    py = row.astype(np.float32) + np.float32(0.5)
    cf = coef[k]
    l0 = cf[:, 0] * px + cf[:, 1] * py + cf[:, 2]
    l1 = cf[:, 3] * px + cf[:, 4] * py + cf[:, 5]
    eps = np.float32(-1e-6)
    inside = (l0 >= eps) & (l1 >= eps) & (l0 + l1 <= 1 - eps)
    ki = k[inside]
    pix = row[inside].astype(np.int64) * w + col[inside]
    z = (cf[inside, 6] * px[inside] + cf[inside, 7] * py[inside] + cf[inside, 8]).astype(np.float64)
    tid = tri[ki]
    np.minimum.at(zbuf, pix, z)
    front = z <= zbuf[pix]
    fbuf[pix[front]] = tid[front]
    return ZBuffer(zbuf.reshape(h, w), fbuf.reshape(h, w))


def visible(
    zb: ZBuffer,
    faces: np.ndarray,
    xy: np.ndarray,
    depth: np.ndarray,
    face: np.ndarray,
    eps: float,
    radius: int = 1,
) -> np.ndarray:
    """Which line samples are visible.

    xy: (k, 2) sample positions in z-buffer pixels; depth: (k,); face: (k,) the
    face each sample lies on; eps: depth tolerance (same unit as depth).
    A sample is visible if it passes the test (in front of, or adjacent to, the
    front-most face) at any pixel within ``radius`` of its own: a line lying
    on a silhouette is not hidden by the edge-on faces it borders, at the cost
    of revealing hidden lines by at most ``radius`` z-buffer pixels.
    Returns (k,) bool. Samples outside the buffer or on empty pixels are visible.
    """
    h, w = zb.depth.shape
    col0 = np.floor(xy[:, 0]).astype(np.int64)
    row0 = np.floor(xy[:, 1]).astype(np.int64)
    out = np.zeros(len(xy), dtype=bool)
    offsets = [(0, 0)] + [(dr, dc) for dr in range(-radius, radius + 1) for dc in range(-radius, radius + 1) if (dr, dc) != (0, 0)]
    todo = np.arange(len(xy))
    for dr, dc in offsets:
        if len(todo) == 0:
            break
        col, row = col0[todo] + dc, row0[todo] + dr
        inb = (col >= 0) & (col < w) & (row >= 0) & (row < h)
        vis = ~inb
        ii = np.flatnonzero(inb)
        r, c = row[ii], col[ii]
        zf = zb.depth[r, c]
        ff = zb.face[r, c]
        v_in = (depth[todo[ii]] <= zf + eps) | (ff < 0)
        need = np.flatnonzero(~v_in)
        if len(need):
            fa = faces[face[todo[ii[need]]]]  # (q, 3)
            fb = faces[ff[need]]
            v_in[need] = np.any(fa[:, :, None] == fb[:, None, :], axis=(1, 2))
        vis[ii] = v_in
        out[todo[vis]] = True
        todo = todo[~vis]
    return out
