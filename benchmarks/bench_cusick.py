"""The Cusick drape test across the material range, with the project's recipe and mapping.

    python benchmarks/bench_cusick.py [--bend 1e-6 2.5e-6 7.1e-6 2e-5 5e-5] [--stretch 949]
        [--shear 95] [--edge 0.006] [--halve-dt] [--set NAME=VALUE ...] [--out DIR] [--json]

Per material: drape coefficient DC (%), folds, frames to the static rule, the
equilibrium check (dt/4 continuation of the end state, ``equilibrium_frames``)
and seconds. ``--halve-dt`` runs every material again at half the time step and
prints the difference in DC (target: within 3 points). ``--out`` writes a
top view of every specimen (``cusick.png``). Targets (issue 12): DC at most 30 %
at the soft end and at least 80 % at the stiff end, monotonic in bend, 4-10
folds. Real fabrics: chiffon/georgette ~20-30 %, woven dress fabrics 35-60 %,
organdy above 80 %.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_equilibrium import _parse_set  # noqa: E402


def _top_view(results: list, labels: list[str], path: Path, px: int = 220) -> None:
    """A row of top views (shadow grey, disk outline) with their DC under each."""
    import numpy as np
    from PIL import Image, ImageDraw

    from garment_ops.drape.cusick import DISK_RADIUS_M, SPECIMEN_RADIUS_M

    scale = px / (2.2 * SPECIMEN_RADIUS_M)
    img = Image.new("RGB", (px * len(results), px + 34), "white")
    draw = ImageDraw.Draw(img)
    for k, (r, label) in enumerate(zip(results, labels)):
        ox, oy = k * px + px / 2, px / 2
        if r.verts is not None and np.all(np.isfinite(r.verts)):
            for tri in r.verts[r.faces][:, :, :2]:
                draw.polygon([(ox + x * scale, oy - y * scale) for x, y in tri], fill=(150, 160, 185))
        for rad, col in ((SPECIMEN_RADIUS_M, (200, 200, 200)), (DISK_RADIUS_M, (60, 60, 60))):
            draw.ellipse([ox - rad * scale, oy - rad * scale, ox + rad * scale, oy + rad * scale], outline=col)
        draw.text((k * px + 6, px + 2), label, fill="black")
        draw.text((k * px + 6, px + 17), f"DC {100 * r.drape_coefficient:.1f} %, {r.folds} folds", fill="black")
    img.save(path)


def main(argv=None) -> int:
    from garment_ops.drape.cusick import cusick_test
    from garment_ops.drape.settings import DrapeSettings, settings_with
    from garment_ops.patterns.material import Material

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bend", type=float, nargs="+", default=[1e-6, 2.5e-6, 7.1e-6, 2e-5, 5e-5], help="N*m")
    ap.add_argument("--stretch", type=float, nargs="+", default=[949.0], help="N/m")
    ap.add_argument("--shear", type=float, default=None, help="N/m (default: stretch / 10)")
    ap.add_argument("--edge", type=float, default=0.006, help="specimen mesh spacing, metres")
    ap.add_argument("--density", type=float, default=None, help="kg/m^2 (default: the mapping's)")
    ap.add_argument("--halve-dt", action="store_true", help="also run at half the time step")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a DrapeSettings override")
    ap.add_argument("--out", type=Path, default=None, help="folder for cusick.png")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    base = settings_with(_parse_set(args.set), DrapeSettings())
    variants = [("recipe", base)]
    if args.halve_dt:
        variants.append(("half dt", replace(base, substeps=base.substeps * 2)))
    rows, shown, labels = [], [], []
    for stretch in args.stretch:
        shear = args.shear if args.shear is not None else stretch / 10.0
        for bend in args.bend:
            mat = Material(stretch=stretch, bend=bend, shear=shear)
            row = {"stretch": stretch, "shear": shear, "bend": bend}
            for name, s in variants:
                r = cusick_test(mat, s, edge_m=args.edge, density=args.density)
                row[name] = {"dc": r.drape_coefficient, "folds": r.folds, "frames": r.frames, "settled": r.settled,
                             "equilibrium_mean_m": r.equilibrium_mean_m, "equilibrium_p95_m": r.equilibrium_p95_m,
                             "seconds": r.seconds}
                print(f"  stretch {stretch:g} bend {bend:.2g} [{name}]: DC {100 * r.drape_coefficient:5.1f} %, "
                      f"{r.folds} folds, {r.frames} frames{'' if r.settled else ' (not static)'}, "
                      f"check {1e3 * r.equilibrium_mean_m:.1f}/{1e3 * r.equilibrium_p95_m:.1f} mm, {r.seconds:.0f} wall s",
                      file=sys.stderr, flush=True)
                if name == "recipe":
                    shown.append(r)
                    labels.append(f"bend {bend:.1e}" + (f", {stretch:g} N/m" if len(args.stretch) > 1 else ""))
            rows.append(row)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        _top_view(shown, labels, args.out / "cusick.png")
    if args.json:
        print(json.dumps({"edge_m": args.edge, "settings": _parse_set(args.set), "rows": rows}, indent=2))
        return 0
    print(f"Cusick drape test (30 cm specimen, 18 cm disk, mesh {1000 * args.edge:.0f} mm, "
          f"{base.fps * base.substeps:.0f} Hz recipe, overrides {_parse_set(args.set) or 'none'})")
    head = f"{'stretch':>8s} {'bend N*m':>9s} {'DC %':>6s} {'folds':>5s} {'frames':>6s} {'check mm':>10s}"
    if args.halve_dt:
        head += f" {'DC % dt/2':>10s} {'diff':>6s}"
    print(head)
    for row in rows:
        r = row["recipe"]
        line = (f"{row['stretch']:8.0f} {row['bend']:9.2g} {100 * r['dc']:6.1f} {r['folds']:5d} {r['frames']:6d} "
                f"{1e3 * r['equilibrium_mean_m']:4.1f}/{1e3 * r['equilibrium_p95_m']:<5.1f}")
        if args.halve_dt:
            h = row["half dt"]
            line += f" {100 * h['dc']:10.1f} {100 * (h['dc'] - r['dc']):+6.1f}"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
