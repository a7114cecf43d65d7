"""Retarget a design to other bodies with a trained model: ``garment retarget`` /
``python -m workflows.retarget``.

Thin: load the type's model (a model folder, or the MLflow registry by alias), call
:func:`garment_ops.learn.retarget.retarget`, write per target ``retarget_<i>.json``
(G', the body, style distances), ``drape_<i>.obj`` (the retargeted predicted drape, with
UVs) and ``naive_<i>.obj`` (the same G on the new body), plus ``source.obj`` and
``summary.json``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from garment_ops.errors import GarmentError, ParameterError
from garment_ops.limits import clip

TYPES = ("shirt", "skirt", "kimono")


def load_model(garment_type: str, *, mlflow_uri: str | None = None, alias: str | None = None,
               model_dir: str | None = None):
    """(GarmentModel, source text) of one type from a model folder (``model.json``, or a
    folder of ``<type>/`` model folders) or from ``garment-<type>@alias`` in the registry."""
    from garment_ops.learn.model import GarmentModel

    if model_dir and mlflow_uri:
        raise GarmentError("give either --model DIR or --mlflow-uri URI (with --alias), not both")
    if model_dir:
        d = Path(model_dir)
        for cand in (d, d / garment_type):
            if (cand / "model.json").exists():
                m = GarmentModel.load(cand)
                if m.garment_type != garment_type:
                    raise GarmentError(f"the model in {cand} is a {m.garment_type} model, not a {garment_type} one")
                return m, str(cand)
        raise GarmentError(f"no {garment_type} model in {d} (expected model.json or {garment_type}/model.json)")
    if not mlflow_uri:
        raise GarmentError("give --model DIR, or --mlflow-uri URI with --alias NAME")
    from . import tracking as T

    uri = T.resolve_uri(mlflow_uri, ".")
    if uri is None:
        raise GarmentError(f"--mlflow-uri {clip(mlflow_uri)} names no registry")
    alias = alias or "production"
    d, version = T.download_model(uri, garment_type, alias)
    return GarmentModel.load(d), f"{T.registered_name(garment_type)} version {version} (@{alias})"


# ---------------------------------------------------------------- reading the inputs


def read_design(path: str, garment_type: str | None = None) -> tuple[dict, dict, list | None]:
    """(params, material, betas or None) from a JSON file: {"params": {...}, "material": {...},
    "betas": [...]} (material and betas optional), a plain {name: value} of garment
    parameters, or a pattern.json written by ``garment pattern``."""
    from garment_ops.inputs import parse_json, read_text

    data = parse_json(read_text(path, "--params"), "--params", path)
    if not isinstance(data, dict):
        raise ParameterError(f"--params: {path} must hold a JSON object, got a {type(data).__name__}")
    betas = data.get("betas", data.get("body_betas"))
    if garment_type and data.get("garment_type") not in (None, garment_type) and ("parameters" in data or "params" in data):
        raise ParameterError(f"--params: {path} describes a {clip(data['garment_type'])}, not a {garment_type}")
    if "parameters" in data:  # garment pattern's pattern.json
        params, material = data["parameters"], data.get("material", {})
    elif "params" in data:
        unknown = [k for k in data if k not in ("params", "material", "betas", "garment_type")]
        if unknown:
            raise ParameterError(f"--params: unknown key(s) {', '.join(clip(k) for k in unknown[:8])}; "
                                 "expected params, material, betas")
        params, material = data["params"], data.get("material", {})
    else:
        params, material, betas = data, {}, None
    return _values(params, "--params: params"), _values(material or {}, "--params: material"), betas


def _values(section: Any, what: str) -> dict:
    """{name: number} from {name: number} or {name: {"value": number}}."""
    if not isinstance(section, dict):
        raise ParameterError(f"{what} must be a JSON object of name: value, got a {type(section).__name__}")
    return {k: (v["value"] if isinstance(v, dict) and "value" in v else v) for k, v in section.items()}


def parse_bodies(to_betas: list[str] | None, seeds: str | None):
    """(n, 10) target betas from --to-betas "b0,..;b0,.." (repeatable) or --to-body-seeds N,M,..."""
    import numpy as np

    from garment_ops.body import NUM_BETAS, sample_betas, validate_betas
    from garment_ops.inputs import parse_betas
    from garment_ops.limits import check_seed

    if bool(to_betas) == bool(seeds):
        raise ParameterError("give the target bodies with --to-betas or --to-body-seeds (one of them)")
    rows = []
    if to_betas:
        for text in to_betas:
            for part in text.split(";"):
                if not part.strip():
                    continue
                i = len(rows)
                try:
                    values = parse_betas(part)
                except ParameterError as exc:
                    raise ParameterError(f"--to-betas body {i}: {str(exc).removeprefix('--betas: ')}") from None
                if len(values) != NUM_BETAS:
                    raise ParameterError(f"--to-betas body {i}: expected {NUM_BETAS} comma-separated values, got {len(values)}")
                try:
                    rows.append(validate_betas(values))
                except ParameterError as exc:
                    raise ParameterError(f"--to-betas body {i}: {exc}") from None
    else:
        for s in seeds.split(","):
            if s.strip():
                rows.append(sample_betas(np.random.default_rng(check_seed(s.strip(), "--to-body-seeds: a seed"))))
    if not rows:
        raise ParameterError("no target body given")
    return np.stack(rows)


def source_betas(arg: list[str] | None, from_file):
    import numpy as np

    from garment_ops.body import validate_betas
    from garment_ops.inputs import betas_from_text

    if arg is not None:
        return betas_from_text(",".join(arg))
    if from_file is None:
        raise ParameterError("give --betas (the body the design was made for); the --params file holds none")
    try:
        return validate_betas(np.asarray(from_file, np.float64))
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"--params: betas: {exc}") from None


# ---------------------------------------------------------------- running and writing


def run_retarget(model, params: dict, material: dict, betas, targets, out_dir: str | Path, *, source: str = "",
                 max_iter: int | None = None, proximity: float | None = None, metric: str = "auto",
                 trust_radius: float | None = None) -> dict:
    """Retarget, write the files into ``out_dir`` and return the summary dict."""
    from garment_ops.drape.export import write_obj_uv
    from garment_ops.learn.retarget import (DEFAULT_MAX_ITER, DEFAULT_PROXIMITY, DEFAULT_TRUST_RADIUS, retarget,
                                            source_drape)

    max_iter = max_iter or DEFAULT_MAX_ITER
    proximity = DEFAULT_PROXIMITY if proximity is None else proximity
    trust_radius = DEFAULT_TRUST_RADIUS if trust_radius is None else trust_radius
    t0 = time.perf_counter()
    results = retarget(model, params, material, betas, targets, max_iter=max_iter, proximity=proximity,
                       metric=metric, trust_radius=trust_radius)
    seconds = time.perf_counter() - t0
    src, _ = model.resolve_contact(source_drape(model, params, material, betas), [float(b) for b in betas])
    out = Path(out_dir)
    rows = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_obj_uv(out / "source.obj", src, model.template.faces, model.template.uv)
        for i, r in enumerate(results):
            verts, contact = model.resolve_contact(r.verts, r.betas)  # the drapes as the service shows them
            naive, _ = model.resolve_contact(r.naive_verts, r.betas)
            d = {"index": i, **r.to_dict(), "largest_change": _largest_change(model, params, r.params),
                 "contact": contact.to_dict(), "drape": f"drape_{i}.obj", "naive": f"naive_{i}.obj"}
            (out / f"retarget_{i}.json").write_text(json.dumps(d, indent=1))
            write_obj_uv(out / f"drape_{i}.obj", verts, model.template.faces, model.template.uv)
            write_obj_uv(out / f"naive_{i}.obj", naive, model.template.faces, model.template.uv)
            rows.append(d)
        summary = {
            "garment_type": model.garment_type, "model": source, "out": str(out),
            "source": {"params": {s["name"]: float(params.get(s["name"], s["default"])) for s in model.space.param_specs},
                       "material": results[0].material, "betas": [float(b) for b in betas], "drape": "source.obj"},
            "max_iter": max_iter, "proximity": proximity, "metric": metric, "trust_radius": trust_radius,
            "targets": rows, "seconds": seconds,
            "ms_per_target": 1000.0 * seconds / len(results),
        }
        (out / "summary.json").write_text(json.dumps(summary, indent=1))
    except OSError as exc:
        raise GarmentError(f"cannot write into {out}: {exc.strerror or exc}") from None
    return summary


def _largest_change(model, params: dict, new: dict) -> dict:
    """The parameter that moved most, in % of its range."""
    best = None
    for s in model.space.param_specs:
        a, b = float(params.get(s["name"], s["default"])), float(new[s["name"]])
        pct = 100.0 * (b - a) / (float(s["high"]) - float(s["low"]))
        if best is None or abs(pct) > abs(best["pct_of_range"]):
            best = {"name": s["name"], "from": a, "to": b, "unit": s.get("unit", ""), "pct_of_range": pct}
    return best


def format_table(summary: dict) -> str:
    n = len(summary["targets"])
    lines = [f"{summary['garment_type']}: retargeted to {n} {'body' if n == 1 else 'bodies'} in "
             f"{summary['seconds']:.2f} s ({summary['ms_per_target']:.0f} ms each; model {summary['model']})",
             "  #  style distance naive -> retargeted  iterations  sewable  largest change (% of its range)"]
    for r in summary["targets"]:
        c = r["largest_change"]
        sew = {True: "yes", False: "NO", None: "-"}[r["sewable"]] + ("" if r["fallback"] is None else f" (t={r['fallback']:.2f})")
        lines.append(f"  {r['index']:<2} {r['naive_style_distance']:>8.4f} -> {r['style_distance']:<8.4f}"
                     f"{'':>12}{r['iterations']:>5}      {sew:<8} {c['name']} {c['from']:.4g} -> {c['to']:.4g} "
                     f"({c['pct_of_range']:+.0f} %)")
    lines.append(f"wrote {summary['out']}/{{summary.json, source.obj, retarget_<i>.json, drape_<i>.obj, naive_<i>.obj}}")
    return "\n".join(lines)


def add_retarget_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--type", required=True, choices=TYPES, help="garment type")
    p.add_argument("--params", required=True, metavar="FILE.json",
                   help='the design: {"params": {name: value}, "material": {...}, "betas": [...]} (material and betas '
                   "optional), a plain {name: value}, or a pattern.json written by 'garment pattern'")
    p.add_argument("--betas", nargs="+", metavar="B",
                   help="the body the design was made for: 10 coordinates, comma- or space-separated "
                   "(--betas=-1,0,... when the first is negative; default: the --params file's betas)")
    tgt = p.add_mutually_exclusive_group(required=True)
    tgt.add_argument("--to-betas", action="append", metavar='"B0,..;B0,.."',
                     help="target bodies: 10 values each, bodies separated by ';' (repeatable; "
                     "--to-betas=-1,... when the first is negative)")
    tgt.add_argument("--to-body-seeds", metavar="N,M,..", help="target bodies sampled from these seeds")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument("--mlflow-uri", metavar="URI", help="the MLflow registry to take the model from")
    p.add_argument("--alias", metavar="NAME", help="registered model alias (default: production)")
    p.add_argument("--model", metavar="DIR", help="a model folder (model.json) or a folder of <type>/ model folders")
    p.add_argument("--max-iter", type=int, metavar="N", help="L-BFGS-B iterations per body (default 50)")
    p.add_argument("--proximity", type=float, metavar="W",
                   help="weight of the pull towards the original parameters (default: the library's; 0: style alone)")
    p.add_argument("--metric", default="auto", metavar="NAME",
                   help="the style metric kept across bodies: auto or siamese (the model's Siamese embedding), or params, "
                   "mesh or both (closed-form maps of the parameters, of the mesh, or parameters beside siamese; need "
                   "the model's style maps, python -m workflows.style_map)")
    p.add_argument("--trust-radius", type=float, metavar="R",
                   help="each parameter stays within R of the original (as a share of its range, 0 < R <= 1; "
                   "default 1: the whole box)")
    p.add_argument("--json", action="store_true", help="print JSON")


def retarget_from_args(args: argparse.Namespace) -> int:
    params, material, file_betas = read_design(args.params, args.type)
    betas = source_betas(args.betas, file_betas)
    targets = parse_bodies(args.to_betas, args.to_body_seeds)
    if args.max_iter is not None and args.max_iter < 1:
        raise ParameterError("--max-iter must be >= 1")
    model, source = load_model(args.type, mlflow_uri=args.mlflow_uri, alias=args.alias, model_dir=args.model)
    summary = run_retarget(model, params, material, betas, targets, args.out, source=source, max_iter=args.max_iter,
                           proximity=args.proximity, metric=args.metric, trust_radius=args.trust_radius)
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(format_table(summary))
    return 0


def main(argv: list[str] | None = None) -> int:
    from garment_ops.limits import one_line

    p = argparse.ArgumentParser(prog="python -m workflows.retarget", description=__doc__.splitlines()[0])
    add_retarget_args(p)
    args = p.parse_args(argv)
    try:
        return retarget_from_args(args)
    except GarmentError as exc:
        print(f"retarget: error: {one_line(str(exc))}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
