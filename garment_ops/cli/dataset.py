"""``garment dataset build|resketch|info|show|verify``: build a dataset on Ray, re-render its
sketches, summarise a store, export one sample, check every chunk."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from garment_ops.errors import GarmentError

from .patterns import TYPES


def register(subparsers) -> None:
    p = subparsers.add_parser("dataset", help="build, summarise and inspect garment datasets (Zarr v3 stores)")
    sub = p.add_subparsers(dest="dataset_command", metavar="ACTION", required=True)

    b = sub.add_parser(
        "build", help="build (or resume, or grow) a dataset on Ray",
        description="Drape and sketch every pending sample of a config into its store. Starts a local Ray "
        "unless --address or RAY_ADDRESS names a cluster. Running it again on the same store continues "
        "where it stopped; a larger samples_per_type appends.",
    )
    from workflows.build_dataset import add_build_args  # light: Ray is imported when a build runs

    add_build_args(b)
    b.set_defaults(handler=run_build)

    r = sub.add_parser(
        "resketch", help="re-render every ok sample's sketches from its stored drape with today's sketch code",
        description="Re-render the sketches of every ok sample from its stored drape (no simulation) on Ray, in "
        "place or on a copy (--out), and record the sketch settings and code version in the store. Drapes, "
        "status and every other array are left as they are. Resumable: running it again finishes the rest; "
        "until every ok sample of a type is redrawn, the type is marked as being resketched and learning "
        "refuses it. Exit status 0: done; 1: samples could not be drawn (kept as they were); 2: bad store; "
        "130: interrupted.",
    )
    from workflows.resketch import add_resketch_args  # light: Ray is imported when a resketch runs

    add_resketch_args(r)
    r.set_defaults(handler=run_resketch)

    i = sub.add_parser("info", help="counts per type, status and split, failure reasons, sizes")
    i.add_argument("store", metavar="STORE", help="a store path or fsspec URL")
    i.add_argument("--json", action="store_true", help="print JSON")
    i.set_defaults(handler=run_info)

    s = sub.add_parser("show", help="write one sample's drape.obj, body.obj, sketch PNGs and report.json")
    s.add_argument("store", metavar="STORE")
    s.add_argument("type", choices=TYPES, help="garment type")
    s.add_argument("index", type=int, help="sample index")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    s.add_argument("--json", action="store_true", help="print JSON")
    s.set_defaults(handler=run_show)

    v = sub.add_parser(
        "verify", help="read every chunk of a store and report damaged samples (--repair: mark them pending)",
        description="Read every chunk of every sample and report the damaged ones (undecodable chunks, lost chunks "
        "of ok samples, missing groups or arrays). With --repair, damaged samples are reset to pending so that the "
        "next build on the store simulates them again, and nothing else. Exit status 0: clean or repaired; "
        "1: damage found and not repaired.",
    )
    v.add_argument("store", metavar="STORE", help="a store path or fsspec URL")
    v.add_argument("--repair", action="store_true", help="mark damaged samples pending (takes the store's lease)")
    v.add_argument("--json", action="store_true", help="print JSON")
    v.set_defaults(handler=run_verify)


def run_build(args: argparse.Namespace) -> int:
    from workflows.build_dataset import build_from_args

    return build_from_args(args)


def run_resketch(args: argparse.Namespace) -> int:
    from workflows.resketch import resketch_from_args

    return resketch_from_args(args)


def run_info(args: argparse.Namespace) -> int:
    from garment_ops.cli import emit
    from garment_ops.dataset import store as S
    from garment_ops.dataset.info import summary
    from workflows.build_dataset import format_summary

    from garment_ops.dataset.lease import describe, holder_of

    s = summary(args.store)
    root = S.open_root(args.store, "r")
    s["config"] = dict(root.attrs).get("config", {})
    s["builds"] = dict(root.attrs).get("builds", [])[-5:]
    holder = holder_of(S.normalise_url(args.store))
    s["lease"] = describe(holder) if holder else None
    emit(format_summary(s), s, args.json)
    return 0


def run_verify(args: argparse.Namespace) -> int:
    from garment_ops.cli import emit
    from garment_ops.dataset import lease as L
    from garment_ops.dataset import store as S
    from garment_ops.dataset.verify import format_report, verify

    url = S.normalise_url(args.store)
    if args.repair:
        S.open_root(url, "r")  # a missing or foreign store is refused before a lease is written next to it
        lease = L.acquire(url, "garment dataset verify --repair")
        try:
            report = verify(url, repair=True)
        finally:
            lease.release()
    else:
        report = verify(url)
    emit(format_report(report), report.to_dict(), args.json)
    return 0 if report.clean or args.repair else 1


def run_show(args: argparse.Namespace) -> int:
    import numpy as np

    from garment_ops.body import make_body, write_obj
    from garment_ops.cli import emit
    from garment_ops.dataset import read_sample
    from garment_ops.drape.export import write_obj_uv, write_report
    from garment_ops.sketch import save_png

    rec = read_sample(args.store, args.type, args.index)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GarmentError(f"cannot create {out}: {exc.strerror or exc}") from None
    files = {}
    if np.all(np.isfinite(rec["verts"])):
        files["drape"] = write_obj_uv(out / "drape.obj", rec["verts"], rec["faces"], rec["uv"])
    if np.all(np.isfinite(rec["betas"])):
        body = make_body(rec["betas"])
        files["body"] = out / "body.obj"
        write_obj(files["body"], body.verts, body.faces)
    if rec["status"] != "pending" and rec["verts"] is not None and np.all(np.isfinite(rec["verts"])):
        for k, img in enumerate(rec["sketches"]):
            files[f"sketch_{k}"] = out / ("sketch.png" if k == 0 else f"sketch_aug{k}.png")
            save_png(img.astype(np.float32) / 255.0, files[f"sketch_{k}"])
    report = {k: v for k, v in rec.items() if k not in ("verts", "uv", "faces", "sketches")}
    report["betas"] = [float(b) for b in rec["betas"]]
    report["files"] = {k: str(v) for k, v in files.items()}
    report["files"]["report"] = str(out / "report.json")
    write_report(out / "report.json", report)
    summary = (f"{args.type} #{args.index}: {rec['status']}" + (f" ({rec['reason']}: {rec['reason_text']})" if rec["reason"] else "")
               + f", {rec['split']} split, simulated {rec['sim_count']}x; wrote {', '.join(Path(v).name for v in report['files'].values())} to {out}")
    emit(summary, report, args.json)
    return 0
