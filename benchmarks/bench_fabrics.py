"""A chiffon-like and a denim-like skirt side by side: how far bending shows in a garment.

    python benchmarks/bench_fabrics.py [--resolution default] [--set NAME=VALUE ...] [--out DIR] [--json]

Drapes the default skirt on the mean body twice with the project's recipe
(DrapeSettings, changed by ``--set`` as in bench_equilibrium.py): chiffon-like
(bend 1e-6 N*m, stretch 300 N/m, shear 30 N/m) and denim-like (5e-5, 3000,
300). Prints per fabric the status, seconds, the hem's mean radius from the
waistband axis and its fold count (garment_ops.drape.quality.hem_profile /
fold_count) and the drape's own equilibrium check; ``--out`` writes
``fabrics.png``: front and side views of both, side by side.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_equilibrium import _parse_set  # noqa: E402

FABRICS = {
    "chiffon-like": {"bend": 1e-6, "stretch": 300.0, "shear": 30.0},
    "denim-like": {"bend": 5e-5, "stretch": 3000.0, "shear": 300.0},
}


def main(argv=None) -> int:
    import numpy as np

    from garment_ops.body import make_body, measure
    from garment_ops.drape import Draper
    from garment_ops.drape.settings import DrapeSettings, settings_with
    from garment_ops.drape.quality import fold_count, hem_profile
    from garment_ops.patterns import make_sample
    from garment_ops.patterns.material import Material

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", choices=("coarse", "default"), default="default")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a DrapeSettings override")
    ap.add_argument("--out", type=Path, default=None, help="folder for fabrics.png")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    overrides = _parse_set(args.set)
    draper = Draper(settings_with(overrides, DrapeSettings()))
    draper.warm_up()
    body = make_body(None)
    rows, pictures = {}, []
    tmpdir = tempfile.TemporaryDirectory(prefix="fabrics-")
    tmp = Path(tmpdir.name)
    for name, mat in FABRICS.items():
        sample = make_sample("skirt", measurements=measure(body), material=Material(**mat), resolution=args.resolution)
        r = draper.drape(sample, body)
        row = {"material": mat, "status": r.status, "reason": r.reason, "seconds": r.seconds, "cpu_seconds": r.cpu_seconds, "frames": r.frames,
               "check_mean_m": r.quality.equilibrium_mean_m, "check_p95_m": r.quality.equilibrium_p95_m}
        if r.verts is not None and r.status == "ok":
            prof = hem_profile(r.verts.astype(np.float64), args.resolution)
            row.update(hem_radius_m=float(prof.mean()), folds=fold_count(prof))
        rows[name] = row
        hem = f"hem {100 * row['hem_radius_m']:.1f} cm, {row['folds']} folds" if "folds" in row else "no hem measure"
        print(f"  {name}: {r.status} {r.reason or ''} {r.seconds:.1f} wall s ({r.cpu_seconds:.1f} CPU s), {hem}", file=sys.stderr, flush=True)
        if args.out and r.verts is not None:
            from garment_ops.drape.preview import render_preview

            path = tmp / f"{name}.png"
            render_preview(path, r.verts, r.faces, body.verts, body.faces,
                           title=f"{name} (bend {mat['bend']:.0e} N*m): {hem}")
            pictures.append(path)
    if args.out and pictures:
        from PIL import Image

        ims = [Image.open(p).convert("RGB") for p in pictures]
        w, h = sum(i.width for i in ims), max(i.height for i in ims)
        canvas = Image.new("RGB", (w, h), "white")
        x = 0
        for im in ims:
            canvas.paste(im, (x, 0))
            x += im.width
        args.out.mkdir(parents=True, exist_ok=True)
        canvas.save(args.out / "fabrics.png")
        print(f"wrote {args.out / 'fabrics.png'}", file=sys.stderr)
    tmpdir.cleanup()
    if args.json:
        print(json.dumps({"resolution": args.resolution, "settings": overrides, "fabrics": rows}, indent=2))
        return 0
    print(f"default skirt on the mean body ({args.resolution} resolution, overrides {overrides or 'none'})")
    print(f"{'fabric':14s} {'status':7s} {'s':>6s} {'hem cm':>7s} {'folds':>5s} {'check mm':>10s}")
    for name, row in rows.items():
        hem = f"{100 * row['hem_radius_m']:7.1f} {row['folds']:5d}" if "folds" in row else f"{'-':>7s} {'-':>5s}"
        check = (f"{1e3 * row['check_mean_m']:.1f}/{1e3 * row['check_p95_m']:.1f}"
                 if row["check_mean_m"] is not None else "-")
        print(f"{name:14s} {row['status']:7s} {row['seconds']:6.1f} {hem} {check:>10s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
