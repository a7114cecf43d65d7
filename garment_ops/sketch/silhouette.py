"""The mannequin: a body's frontal silhouette in the body framing's window.

The designers' canvas shows the body faintly under the strokes at exactly the scale and
position at which sketches are read (:func:`~garment_ops.sketch.strokes.window_transform`),
so a stroke drawn over the mannequin's hip lands where a rendered sketch of a garment at
that hip would. Pure functions of a mesh (no body model imported here): the service passes
``garment_ops.body.make_body(betas)``'s vertices and faces.

Camera as for sketches: orthographic, frontal, looking along +y; image right is world +x,
image up is world +z. Pixel (row i, col j) covers [j, j+1) x [i, i+1) in image coordinates
(col, row), row 0 at the top; the window's bottom edge (row ``size``) is z = window centre
z - side / 2 (the floor, z = 0, for the default window).
"""

from __future__ import annotations

import numpy as np

from .config import SketchConfig
from .strokes import window_transform
from .visibility import rasterize_depth

__all__ = ["silhouette_mask", "silhouette_outline"]


def silhouette_mask(verts: np.ndarray, faces: np.ndarray, config: SketchConfig = SketchConfig(),
                    scale: int = 1) -> np.ndarray:
    """The mesh's frontal silhouette in the body window, as a mask.

    verts: (n, 3) float, metres, z up (a body: feet on z = 0, facing -y); faces: (m, 3) int.
    Returns (scale * size, scale * size) bool, True where a pixel centre is covered by a
    projected triangle; ``size`` is ``config.size`` (224 px: 140 px per metre for the
    default 1.6 m window, times ``scale``). Whatever lies outside the window is clipped
    (the mean body's head top, 1.615 m, is 1.5 cm above the default window).
    """
    side = int(config.size) * int(scale)
    s, t = window_transform(config, size=side)
    v = np.asarray(verts, dtype=np.float64)
    xy = np.stack([s * v[:, 0] + t[0], -s * v[:, 2] + t[1]], axis=1)
    zb = rasterize_depth(xy, v[:, 1], np.asarray(faces, dtype=np.int64), (side, side))
    return zb.face >= 0


def silhouette_outline(verts: np.ndarray, faces: np.ndarray, config: SketchConfig = SketchConfig(),
                       scale: int = 4, tolerance_px: float = 0.2) -> list[np.ndarray]:
    """The silhouette's boundary as closed polygons in output image pixels.

    verts, faces: as for :func:`silhouette_mask`. The mask is computed at ``scale`` times
    ``config.size`` (4: 896 px) and its boundary traced and simplified to within
    ``tolerance_px`` output pixels. Returns a list of (k, 2) float64 arrays of (col, row)
    points in pixels of a ``config.size`` image (first point repeated last): the outer
    outline and the holes (between arm and torso, between the legs); filled with the
    even-odd rule they give the mask back. Empty when no part of the mesh is in the window.
    """
    from skimage.measure import approximate_polygon, find_contours

    mask = silhouette_mask(verts, faces, config, scale)
    if not mask.any():
        return []
    padded = np.pad(mask, 1).astype(np.float32)  # closes the loops that meet the window's edge
    out = []
    for c in find_contours(padded, 0.5):
        # contour (row, col) in padded index space -> image (col, row): centre of pixel j is j + 0.5
        pts = np.stack([c[:, 1] - 0.5, c[:, 0] - 0.5], axis=1) / scale
        pts = np.clip(pts, 0.0, float(config.size))
        pts = approximate_polygon(pts, tolerance=tolerance_px)
        if len(pts) >= 4:
            out.append(pts)
    return out
