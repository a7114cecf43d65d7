"""``garment drape``: sew and drape one garment on one body with Newton (CPU, or CUDA with ``--device``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from garment_ops.errors import GarmentError

from .patterns import TYPES, add_sample_args


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "drape",
        help="drape a garment on a body (Newton Style3D; CPU, or CUDA with --device)",
        description="Build a garment's pattern on a body, sew it, drape it and write drape.obj (template "
        "topology with UVs), body.obj, pattern.json, report.json and preview.png into DIR.",
    )
    p.add_argument("type", choices=TYPES, help="garment type")
    add_sample_args(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument("--budget", type=float, default=None, metavar="S", help="CPU-time budget per attempt, seconds (the wall clock stops it only far beyond)")
    p.add_argument("--device", default="cpu", metavar="{cpu,cuda,auto}",
                   help="Warp device of the simulation: cpu (default), cuda, or auto (cuda when Warp finds one, else cpu)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=run_drape)


def run_drape(args: argparse.Namespace) -> int:
    import dataclasses
    import time

    from garment_ops.body import write_obj
    from garment_ops.cli import emit
    from garment_ops.drape import Draper, DrapeSettings
    from garment_ops.drape.export import write_obj_uv, write_report
    from garment_ops.drape.preview import render_preview
    from garment_ops.patterns import export
    from garment_ops.cli.patterns import sample_from_args

    from garment_ops.drape.device import resolve_device

    t0 = time.perf_counter()
    device = resolve_device(args.device, "--device")  # before any work: CUDA where there is none is one line
    sample, body = sample_from_args(args.type, args)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GarmentError(f"cannot create {out}: {exc.strerror or exc}") from None
    settings = DrapeSettings(device=device)
    if args.budget is not None:
        import math

        if not (math.isfinite(args.budget) and 0 < args.budget <= 1e6):
            raise GarmentError("--budget must be a positive number of seconds, at most 1e6")
        settings = dataclasses.replace(settings, budget_s=float(args.budget))
    draper = Draper(settings)
    compile_s = draper.warm_up()
    result = draper.drape(sample, body)
    report = result.report()
    report["compile_seconds"] = compile_s
    report["device"] = device
    report["resolution"] = args.resolution
    report["seed"] = args.seed
    report["betas"] = [float(b) for b in body.betas]
    report["material"] = dataclasses.asdict(sample.material)
    files = {
        "drape": out / "drape.obj",
        "body": out / "body.obj",
        "pattern": out / "pattern.json",
        "report": out / "report.json",
        "preview": out / "preview.png",
    }
    try:
        if result.verts is not None:
            write_obj_uv(files["drape"], result.verts, result.faces, result.uv)
            render_preview(
                files["preview"], result.verts, result.faces, body.verts, body.faces,
                title=f"{args.type}: {result.status}" + (f" ({result.reason})" if result.reason else ""),
            )
        write_obj(files["body"], body.verts, body.faces)
        export.write_json(sample, files["pattern"])
        report["files"] = {k: str(v) for k, v in files.items() if v.exists() or k == "report"}
        report["total_seconds"] = time.perf_counter() - t0
        write_report(files["report"], report)
    except OSError as exc:
        raise GarmentError(f"cannot write into {out}: {exc.strerror or exc}") from None
    q = result.quality
    lines = [
        f"{args.type} ({args.resolution}): {result.status}" + (f", reason {result.reason}" if result.reason else "")
        + f" after {result.frames} frames, {result.cpu_seconds:.1f} CPU s / {result.seconds:.1f} wall s on {device} "
        f"(+{compile_s:.1f} wall s kernel load), {result.attempts} attempt(s)",
        f"  penetration {100 * q.inside_fraction:.1f} % of vertices > 2 mm, max {1000 * q.max_penetration_m:.1f} mm; "
        f"strain p99 {100 * q.strain_p99:.1f} %, max {100 * q.strain_max:.1f} %; "
        f"self-intersections {q.self_intersections}; end speed {100 * q.mean_speed:.2f} cm/s",
        f"  anchor drop {100 * q.anchor_drop_m:.1f} cm; sleeve offset {100 * q.sleeve_offset_m:.1f} cm; "
        f"seam gap before weld {1000 * q.seam_gap_m:.1f} mm",
        f"wrote {out}/{{drape.obj, body.obj, pattern.json, report.json, preview.png}}",
    ]
    emit("\n".join(lines), report, args.json)
    return 0
