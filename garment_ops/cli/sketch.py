"""``garment sketch``: render, normalise and describe sketches of drapes.

    garment sketch render MESH.obj --out SKETCH.png [--augment SEED] [--size 224]
    garment sketch normalize IN_IMAGE --out SKETCH.png [--size 224]
    garment sketch hog SKETCH.png [--json]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import seed_arg


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sketch",
        help="line drawings of drapes: render a mesh, normalise a hand-drawn sketch, HOG",
        description="Sketches: frontal line drawings (contours, suggestive contours, hems) of a mesh.",
    )
    sub = p.add_subparsers(dest="sketch_command", metavar="SUBCOMMAND", required=True)

    r = sub.add_parser(
        "render", help="render a triangle mesh (e.g. drape.obj) as a sketch PNG",
        description="Render a triangle mesh as a sketch PNG. A mesh with non-manifold edges (an edge shared by "
        "three or more faces) is still rendered, with one warning line on stderr naming how many there are: "
        "contours along such edges may be missing or doubled.")
    r.add_argument("mesh", type=Path, metavar="MESH", help="triangle mesh (OBJ, PLY, STL, ...), z up, front facing -y")
    r.add_argument("--out", type=Path, required=True, help="output PNG")
    r.add_argument("--augment", type=seed_arg, default=None, metavar="SEED", help="seeded hand-made look")
    r.add_argument("--size", type=int, default=224, help="image side in pixels (default 224)")
    r.add_argument("--line-width", type=float, default=None, help="line width in pixels (default 2)")
    r.add_argument("--framing", choices=("body", "fit"), default="body",
                   help="body (default): the image is the body window (1.6 m a side, 140 px/m at 224 px; the mesh in the body's frame, metres); fit: scale-free, the drawing's diagonal fills the image")
    r.add_argument("--json", action="store_true", help="print a JSON summary")
    r.set_defaults(handler=_render)

    n = sub.add_parser("normalize", help="bring a hand-drawn sketch to the framing and line width of rendered ones")
    n.add_argument("image", type=Path, metavar="IN_IMAGE", help="PNG or JPEG, any size and background")
    n.add_argument("--out", type=Path, required=True, help="output PNG")
    n.add_argument("--size", type=int, default=224, help="image side in pixels (default 224)")
    n.add_argument("--line-width", type=float, default=None, help="line width in pixels (default 2)")
    n.add_argument("--framing", choices=("body", "fit"), default="body",
                   help="body (default): the image is read at the canvas's scale (the whole image is the body window); fit: scale-free, the drawing's diagonal fills the image")
    n.add_argument("--json", action="store_true", help="print a JSON summary")
    n.set_defaults(handler=_normalize)

    h = sub.add_parser("hog", help="HOG descriptor of a sketch")
    h.add_argument("image", type=Path, metavar="SKETCH", help="sketch PNG")
    h.add_argument("--json", action="store_true", help="print the descriptor as JSON")
    h.set_defaults(handler=_hog)


def _config(args):
    from garment_ops.sketch import SketchConfig

    kw = {"size": args.size, "framing": args.framing}
    if args.line_width is not None:
        kw["line_width"] = args.line_width
    return SketchConfig(**kw)


def _load_mesh(path: Path):
    from garment_ops.io import read_mesh

    return read_mesh(path)


def _render(args: argparse.Namespace) -> int:
    import sys

    from garment_ops.cli import emit
    from garment_ops.sketch import extract_strokes, render_sketch, save_png
    from garment_ops.sketch.contours import non_manifold_edges

    config = _config(args)
    verts, faces = _load_mesh(args.mesh)
    bad = non_manifold_edges(faces, len(verts))
    if bad:
        print(f"garment sketch render: warning: {args.mesh} has {bad} non-manifold edge{'s' if bad != 1 else ''} "
              "(shared by three or more faces); contours along them may be missing or doubled", file=sys.stderr)
    img = render_sketch(verts, faces, config, augment_seed=args.augment)
    save_png(img, args.out)
    ink = float((1.0 - img).sum() / img.size)
    payload = {
        "mesh": str(args.mesh),
        "out": str(args.out),
        "vertices": int(len(verts)),
        "faces": int(len(faces)),
        "size": config.size,
        "framing": config.framing,
        "augment_seed": args.augment,
        "ink_fraction": round(ink, 5),
        "non_manifold_edges": bad,
    }
    if args.augment is None:
        kinds = {}
        for st in extract_strokes(verts, faces, config):
            kinds[st.kind] = kinds.get(st.kind, 0) + 1
        payload["strokes"] = kinds
    emit(f"wrote {args.out} ({config.size}x{config.size}) from {len(verts)} vertices", payload, args.json)
    return 0


def _normalize(args: argparse.Namespace) -> int:
    from garment_ops.cli import emit
    from garment_ops.sketch import normalize_user_sketch, save_png

    config = _config(args)
    img = normalize_user_sketch(args.image, config)
    save_png(img, args.out)
    payload = {"in": str(args.image), "out": str(args.out), "size": config.size, "framing": config.framing}
    emit(f"wrote {args.out} ({config.size}x{config.size}), normalised from {args.image}", payload, args.json)
    return 0


def _hog(args: argparse.Namespace) -> int:
    import numpy as np

    from garment_ops.cli import emit
    from garment_ops.sketch import hog_descriptor, load_png

    from garment_ops.limits import MAX_SKETCH_SIDE
    from garment_ops.sketch.io import SketchImageError, open_image

    w, h = open_image(args.image).size
    if max(w, h) > MAX_SKETCH_SIDE:
        raise SketchImageError(f"{args.image} is {w}x{h} px; a sketch has at most {MAX_SKETCH_SIDE} px a side "
                               "(garment sketch normalize brings a drawing to sketch size)")
    img = load_png(args.image)
    d = hog_descriptor(img)
    payload = {
        "image": str(args.image),
        "shape": [int(img.shape[0]), int(img.shape[1])],
        "dims": int(d.size),
        "norm": float(np.linalg.norm(d)),
        "descriptor": [round(float(x), 6) for x in d],
    }
    emit(f"HOG of {args.image}: {d.size} dims, L2 norm {payload['norm']:.3f}", payload, args.json)
    return 0
