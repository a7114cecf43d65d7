"""``garment params`` and ``garment pattern``; shared argument helpers for
commands that take a garment sample and a body (``garment drape`` uses them)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from garment_ops.errors import GarmentError, ParameterError
from garment_ops.limits import clip
from .common import seed_arg

TYPES = ("shirt", "skirt", "kimono")


# ----------------------------------------------------------------- shared helpers


def add_sample_args(p: argparse.ArgumentParser) -> None:
    """--seed | --params, --betas | --body-seed, --material, --resolution."""
    src = p.add_mutually_exclusive_group()
    src.add_argument("--seed", type=seed_arg, metavar="N", help="draw garment parameters and material from seed N")
    src.add_argument(
        "--params", metavar="FILE.json",
        help="garment parameters: a JSON object {name: value} (missing names take defaults), "
        "or a pattern.json written by 'garment pattern'",
    )
    body = p.add_mutually_exclusive_group()
    body.add_argument(
        "--betas", nargs="+", metavar="B",
        help="body shape: 10 coordinates, comma- or space-separated (--betas=-1,0,... when the first is negative)",
    )
    body.add_argument("--body-seed", type=seed_arg, metavar="N", help="sample the body shape from seed N")
    p.add_argument(
        "--material", metavar="stretch=V,bend=V,shear=V",
        help="material values (any subset; others default, or come from --seed/--params)",
    )
    p.add_argument("--resolution", choices=("coarse", "default"), default="default", help="template mesh resolution")


def _read_json(path: str) -> Any:
    from garment_ops.inputs import parse_json, read_text

    return parse_json(read_text(path, "--params"), "--params", path)


def _values(section: Any, what: str) -> dict:
    """{name: number} from {name: number} or {name: {"value": number}}."""
    if not isinstance(section, dict):
        raise ParameterError(f"{what} must be a JSON object of name: value, got a {type(section).__name__}")
    return {k: (v["value"] if isinstance(v, dict) and "value" in v else v) for k, v in section.items()}


def parse_material(text: str | None) -> dict:
    """'stretch=500,bend=1e-5' -> {'stretch': 500.0, 'bend': 1e-05}."""
    if not text:
        return {}
    out = {}
    for item in text.split(","):
        if "=" not in item:
            raise ParameterError(f"--material: expected name=value, got {clip(item.strip())}")
        k, v = (s.strip() for s in item.split("=", 1))
        try:
            out[k] = float(v)
        except ValueError:
            raise ParameterError(f"--material: {clip(k)} = {clip(v)} is not a number") from None
    return out


def body_from_args(args: argparse.Namespace):
    """The Body chosen by --betas / --body-seed (the mean body by default)."""
    import numpy as np

    from garment_ops.body import make_body, sample_betas
    from garment_ops.inputs import betas_from_text

    if getattr(args, "betas", None) is not None:
        raw = args.betas if isinstance(args.betas, str) else ",".join(args.betas)
        return make_body(betas_from_text(raw))
    if getattr(args, "body_seed", None) is not None:
        return make_body(sample_betas(np.random.default_rng(args.body_seed)))
    return make_body(None)


def sample_from_args(garment_type: str, args: argparse.Namespace, body=None):
    """The PatternSample chosen by the shared arguments, on ``body`` (or the
    body of the arguments). Returns (sample, body)."""
    import numpy as np

    from garment_ops.body import measure
    from garment_ops.patterns import params as P
    from garment_ops.patterns import Material, garment, make_sample, sample_params

    g = garment(garment_type)
    body = body if body is not None else body_from_args(args)
    m = measure(body)
    material: dict = {}
    if args.seed is not None:
        rng = np.random.default_rng(args.seed)
        params: Any = sample_params(garment_type, rng)
        material = {k: float(v) for k, v in zip(P.names(Material), P.to_vector(P.sample(Material, rng)))}
    elif args.params is not None:
        data = _read_json(args.params)
        if isinstance(data, dict) and "parameters" in data:
            if data.get("garment_type") not in (None, garment_type):
                raise GarmentError(f"--params: {args.params} describes a {clip(data['garment_type'])}, not a {garment_type}")
            material = _values(data.get("material", {}), "material")
            data = data["parameters"]
        params = P.from_dict(g.params_cls, _values(data, "--params"), partial=True)
    else:
        params = None
    material.update(parse_material(args.material))
    sample = make_sample(garment_type, params, m, material or None, args.resolution, seed=args.seed, betas=body.betas)
    return sample, body


# ----------------------------------------------------------------- commands


def register(subparsers) -> None:
    p = subparsers.add_parser("params", help="list a garment type's parameters with ranges and units")
    p.add_argument("type", choices=TYPES + ("material",), help="garment type (or 'material')")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=run_params)

    p = subparsers.add_parser(
        "pattern", help="write a sewing pattern (SVG, DXF, JSON, flat template mesh)",
        description="Build a garment's sewing pattern on a body and write pattern.svg, pattern.dxf, "
        "pattern.json, panels.obj and preview.png into DIR.",
    )
    p.add_argument("type", choices=TYPES, help="garment type")
    add_sample_args(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=run_pattern)


def run_params(args: argparse.Namespace) -> int:
    from garment_ops.cli import emit
    from garment_ops.patterns import Material, describe, garment

    cls = Material if args.type == "material" else garment(args.type).params_cls
    rows = describe(cls)
    lines = [f"{args.type}: {len(rows)} parameters"]
    for r in rows:
        lines.append(f"  {r['name']:<15} [{r['low']:g}, {r['high']:g}] {r['unit']:<10} default {r['default']:.4g}  {r['doc']}")
    if args.type != "material":
        lines.append("  + material: stretch, bend, shear (garment params material)")
    emit("\n".join(lines), {"type": args.type, "parameters": rows}, args.json)
    return 0


def run_pattern(args: argparse.Namespace) -> int:
    import time

    from garment_ops.cli import emit
    from garment_ops.patterns import export

    t0 = time.perf_counter()
    sample, body = sample_from_args(args.type, args)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        files = {
            "svg": out / "pattern.svg",
            "dxf": out / "pattern.dxf",
            "json": out / "pattern.json",
            "obj": out / "panels.obj",
            "preview": out / "preview.png",
        }
        files["svg"].write_text(export.to_svg(sample))
        export.write_dxf(sample, files["dxf"])
        export.write_json(sample, files["json"])
        export.write_panels_obj(sample, files["obj"])
        export.write_preview(sample, files["preview"])
    except OSError as exc:
        raise GarmentError(f"cannot write into {out}: {exc.strerror or exc}") from None
    seconds = time.perf_counter() - t0
    spec = export.spec(sample)
    values = {k: v["value"] for k, v in spec["parameters"].items()}
    lines = [
        f"{args.type}: {len(sample.pattern.panels)} panels, {len(sample.pattern.stitches)} seams, "
        f"{spec['vertex_count']} vertices, {spec['face_count']} faces ({args.resolution})",
        "  " + ", ".join(f"{k}={v:.3g}" for k, v in values.items()),
        f"  body: height {sample.measurements.height_cm:.1f} cm, chest {sample.measurements.chest_cm:.1f}, "
        f"waist {sample.measurements.waist_cm:.1f}, hip {sample.measurements.hip_cm:.1f}",
        f"wrote {out}/{{pattern.svg, pattern.dxf, pattern.json, panels.obj, preview.png}} in {seconds:.2f} s",
    ]
    payload = {
        "type": args.type,
        "out": str(out),
        "files": {k: str(v) for k, v in files.items()},
        "parameters": values,
        "material": {k: v["value"] for k, v in spec["material"].items()},
        "betas": [float(b) for b in body.betas],
        "vertex_count": spec["vertex_count"],
        "face_count": spec["face_count"],
        "seconds": seconds,
    }
    emit("\n".join(lines), payload, args.json)
    return 0
