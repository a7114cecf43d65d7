"""``garment demo``: the main job on the embedded default.

It samples a body and one garment of each type on it and writes their
patterns, template meshes and preview pictures into an output folder, with an
overview picture of everything. Later stages (drape, sketch, dataset) extend it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from garment_ops.errors import GarmentError
from .common import seed_arg


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="the main job: a sampled body and one garment of each type, written to a folder",
        description="Sample a body and one shirt, skirt and kimono on it (seeded) and write their "
        "patterns (SVG, DXF, JSON), flat template meshes and preview pictures into OUT.",
    )
    p.add_argument("--out", default="out/demo", metavar="DIR", help="output folder (default: out/demo)")
    p.add_argument("--seed", type=seed_arg, default=0, metavar="N", help="seed of the body and the garments (default 0)")
    p.add_argument("--resolution", choices=("coarse", "default"), default="default")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=run)


def _overview(body, samples: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from garment_ops.patterns.export import _layout

    from matplotlib.collections import PolyCollection

    fig = plt.figure(figsize=(16, 6), dpi=100)
    ax = fig.add_subplot(1, 4, 1)
    v = body.verts.astype(np.float64) * 100.0
    tri = v[body.faces]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True) + 1e-12
    front = nrm[:, 1] < 0  # facing the viewer at -y
    order = np.argsort(-tri[front].mean(axis=1)[:, 1])  # far to near
    shade = np.clip(-nrm[front][order] @ np.array([0.3, -0.8, 0.5]), 0.15, 1.0)
    ax.add_collection(PolyCollection(tri[front][order][:, :, [0, 2]], facecolors=plt.cm.bone(0.35 + 0.6 * shade), edgecolors="none"))
    ax.set_xlim(v[:, 0].min() - 5, v[:, 0].max() + 5)
    ax.set_ylim(-2, v[:, 2].max() + 5)
    ax.set_aspect("equal")
    ax.set_title("body (front)")
    ax.set_xlabel("cm")
    for k, (name, s) in enumerate(samples.items()):
        ax = fig.add_subplot(1, 4, k + 2)
        xy = _layout(s)
        f = s.mesh.faces
        ax.triplot(xy[:, 0], xy[:, 1], f, lw=0.2, color="#b0a890")
        for i, panel in enumerate(s.pattern.panels):
            o = np.concatenate([panel.outline(), panel.outline()[:1]]) + (xy[s.panels[i].outline[0]] - panel.outline()[0])
            ax.plot(o[:, 0], o[:, 1], color="k", lw=0.8)
        ax.set_aspect("equal")
        ax.set_title(f"{name}: {len(s.pattern.panels)} panels, {len(xy)} vertices")
        ax.set_xlabel("cm")
    fig.tight_layout()
    fig.savefig(str(path))
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    import time

    import numpy as np

    from garment_ops.body import make_body, measure, sample_betas, write_obj
    from garment_ops.cli import emit
    from garment_ops.patterns import GARMENTS, export, random_sample

    t0 = time.perf_counter()
    out = Path(args.out)
    rng = np.random.default_rng(args.seed)
    betas = sample_betas(rng)
    body = make_body(betas)
    m = measure(body)
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_obj(out / "body.obj", body.verts, body.faces)
        (out / "body.json").write_text(json.dumps({"betas": betas.tolist(), "seed": args.seed, **m.to_dict()}, indent=1) + "\n")
        samples = {}
        for k, name in enumerate(GARMENTS):
            s = random_sample(name, args.seed * 1000 + k, m, args.resolution, betas=betas)
            d = out / name
            d.mkdir(exist_ok=True)
            (d / "pattern.svg").write_text(export.to_svg(s))
            export.write_dxf(s, d / "pattern.dxf")
            export.write_json(s, d / "pattern.json")
            export.write_panels_obj(s, d / "panels.obj")
            export.write_preview(s, d / "preview.png")
            samples[name] = s
        _overview(body, samples, out / "overview.png")
    except OSError as exc:
        raise GarmentError(f"cannot write into {out}: {exc.strerror or exc}") from None
    seconds = time.perf_counter() - t0
    lines = [
        f"body (seed {args.seed}): height {m.height_cm:.1f} cm, chest {m.chest_cm:.1f}, waist {m.waist_cm:.1f}, hip {m.hip_cm:.1f}",
    ]
    for name, s in samples.items():
        lines.append(f"  {name}: {len(s.pattern.panels)} panels, {len(s.pattern.stitches)} seams, {s.mesh.rest_cm.shape[0]} vertices -> {out / name}/")
    lines.append(f"wrote {out.resolve()} (overview.png shows everything) in {seconds:.1f} s")
    payload = {
        "out": str(out.resolve()),
        "seed": args.seed,
        "betas": betas.tolist(),
        "measurements": m.to_dict(),
        "garments": {n: {"dir": str(out / n), "vertices": int(s.mesh.rest_cm.shape[0]), "seed": s.seed} for n, s in samples.items()},
        "seconds": seconds,
    }
    emit("\n".join(lines), payload, args.json)
    return 0
