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
    Scanline spans per (triangle, row) are computed exactly, so only covered
    pixels become fragments; the nearest fragment per pixel wins.
    """
    h, w = shape
    zbuf = np.full(h * w, np.inf)
    fbuf = np.full(h * w, -1, dtype=np.int64)
    p = xy[faces]  # (m, 3, 2)
    X, Y = p[..., 0], p[..., 1]
    area = (X[:, 1] - X[:, 0]) * (Y[:, 2] - Y[:, 0]) - (X[:, 2] - X[:, 0]) * (Y[:, 1] - Y[:, 0])
    rmin = np.maximum(np.ceil(Y.min(axis=1) - 0.5), 0).astype(np.int64)
    rmax = np.minimum(np.floor(Y.max(axis=1) - 0.5), h - 1).astype(np.int64)
    xmin, xmax = X.min(axis=1), X.max(axis=1)
    ok = (rmax >= rmin) & (np.abs(area) > 1e-12) & (xmax >= 0) & (xmin <= w)
    tri = np.flatnonzero(ok)
    if len(tri) == 0:
        return ZBuffer(zbuf.reshape(h, w), fbuf.reshape(h, w))
    # Depth plane z = az * x + bz * y + cz per triangle.
    Xt, Yt = X[tri], Y[tri]
    d = depth[faces[tri]]
    inv = 1.0 / area[tri]
    az = ((Yt[:, 1] - Yt[:, 2]) * d[:, 0] + (Yt[:, 2] - Yt[:, 0]) * d[:, 1] + (Yt[:, 0] - Yt[:, 1]) * d[:, 2]) * inv
    bz = ((Xt[:, 2] - Xt[:, 1]) * d[:, 0] + (Xt[:, 0] - Xt[:, 2]) * d[:, 1] + (Xt[:, 1] - Xt[:, 0]) * d[:, 2]) * inv
    cz = d[:, 0] - az * Xt[:, 0] - bz * Yt[:, 0]
    # One span per (triangle, row).
    nrow = rmax[tri] - rmin[tri] + 1
    k = np.repeat(np.arange(len(tri)), nrow)
    row = rmin[tri][k] + (np.arange(int(nrow.sum())) - np.repeat(np.cumsum(nrow) - nrow, nrow))
    y = row + 0.5
    xl = np.full(len(k), np.inf)
    xr = np.full(len(k), -np.inf)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        ya, yb = Yt[k, i], Yt[k, j]
        xa, xb = Xt[k, i], Xt[k, j]
        lo, hi = np.minimum(ya, yb), np.maximum(ya, yb)
        hit = (y >= lo - 1e-9) & (y <= hi + 1e-9) & (hi > lo)
        dy = np.where(hit, yb - ya, 1.0)
        xc = xa + (y - ya) * (xb - xa) / dy
        xl = np.where(hit, np.minimum(xl, xc), xl)
        xr = np.where(hit, np.maximum(xr, xc), xr)
    valid = xr >= xl
    c0 = np.ceil(np.where(valid, xl, 0.0) - 0.5 - 1e-9)
    c1 = np.floor(np.where(valid, xr, -1.0) - 0.5 + 1e-9)
    c0 = np.maximum(c0, 0).astype(np.int64)
    c1 = np.minimum(c1, w - 1).astype(np.int64)
    n = np.where(valid, np.maximum(c1 - c0 + 1, 0), 0)
    total = int(n.sum())
    if total == 0:
        return ZBuffer(zbuf.reshape(h, w), fbuf.reshape(h, w))
    span = np.repeat(np.arange(len(k)), n)
    col = c0[span] + (np.arange(total) - np.repeat(np.cumsum(n) - n, n))
    kk = k[span]
    rr = row[span]
    z = az[kk] * (col + 0.5) + bz[kk] * (rr + 0.5) + cz[kk]
    pix = rr * w + col
    tid = tri[kk]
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
