"""Sketches of drapes: frontal line drawings of silhouette and folds.

A designer enters the system through a sketch, so a drape is rendered as a
line drawing: occluding contours, suggestive contours (DeCarlo et al. 2003)
and boundary edges (hems, cuffs, openings), with hidden lines removed, drawn
as anti-aliased black lines on white. Hand-drawn sketches are normalised to the
same framing, line width and contrast; HOG descriptors compare sketches.

Camera: orthographic, frontal, looking along +y (the body faces -y); image
right = world +x (the model's left), image up = world +z.

Framing (the same for rendered and hand-drawn sketches): by default the image is
a fixed window of the body's frame (1.6 m a side around the body, 140 px/m at 224
px), so a drawing keeps its absolute size and position and a designer draws over the
mannequin at that scale; the older fit rule (bounding-box diagonal = ``fill * size``,
scale-free) stays available. See :mod:`garment_ops.sketch.strokes`. What drew a set
of sketches is its identity (:mod:`garment_ops.sketch.identity`); models refuse
sketches of another framing.

API (all pure; nothing runs at import)::

    curvature(verts, faces) -> Curvature                 # per-vertex k1, k2, d1, d2, normals
    extract_strokes(verts, faces, config) -> [Stroke]    # visible lines, world (x, z)
    render_sketch(verts, faces, config, augment_seed=None) -> (S, S) float32, white = 1
    augment_strokes(strokes, config, rng) -> (strokes, width_scale, blur)
    normalize_user_sketch(image_or_path, config, fit=False) -> (S, S) float32, white = 1
    window_transform(config) -> (s px/m, t)               # world (x, z) -> pixels, body framing
    silhouette_outline(verts, faces, config) -> [(k, 2)]   # a body's outline in the window (the mannequin)
    sketch_identity(config), check_framing(a, b)          # what drew a set of sketches
    hog_descriptor(img) -> (6084,) float32 for 224 x 224;  hog_distance(a, b) -> float
    hog_descriptors(imgs) -> (n, 6084) float32               # vectorised, equal to scikit-image's
    save_png(img, path), load_png(path) -> (h, w) float32
"""

from .augment import augment_strokes, jitter_config
from .config import AugmentConfig, SketchConfig
from .curvature import Curvature, curvature
from .hog import hog_descriptor, hog_descriptors, hog_distance
from .io import SketchImageError, load_png, save_png
from .render import VIEW, extract_strokes, render_sketch
from .identity import SKETCH_CODE_VERSION, check_framing, identity_of_store, sketch_config_of, sketch_identity
from .silhouette import silhouette_mask, silhouette_outline
from .strokes import Stroke, draw_strokes, fit_strokes, frame_strokes, frame_transform, window_transform
from .user import normalize_user_sketch

__all__ = [
    "AugmentConfig",
    "SKETCH_CODE_VERSION",
    "Curvature",
    "SketchConfig",
    "SketchImageError",
    "Stroke",
    "VIEW",
    "augment_strokes",
    "check_framing",
    "curvature",
    "draw_strokes",
    "extract_strokes",
    "fit_strokes",
    "frame_strokes",
    "frame_transform",
    "hog_descriptor",
    "hog_descriptors",
    "hog_distance",
    "identity_of_store",
    "jitter_config",
    "load_png",
    "normalize_user_sketch",
    "render_sketch",
    "save_png",
    "silhouette_mask",
    "silhouette_outline",
    "sketch_config_of",
    "sketch_identity",
    "window_transform",
]
