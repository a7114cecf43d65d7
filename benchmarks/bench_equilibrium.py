"""Is a drape an equilibrium of its own material? Continue it and see how far it moves.

    python benchmarks/bench_equilibrium.py [--n 3] [--types skirt shirt kimono] [--resolution default]
        [--check-frames 30] [--set iterations=5 --set substeps=10 ...] [--json]

Each sample (seed i on body seed 1000 + i, as bench_drape.py draws them) is
draped with the project's recipe (DrapeSettings, changed by ``--set``), then its
end state is continued with the same model at a quarter of the time step for
``--check-frames`` frames (30 = 0.5 s). Prints per sample the mean and p95
displacement after 0.05 s (the drape's own, cheap check: ``equilibrium_frames``
= 3) and at the end of the long continuation, and the drape's wall seconds without
the check. Targets (issue 12): mean < 5 mm and p95 < 15 mm.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _parse_set(items: list[str]) -> dict:
    from garment_ops.drape.settings import SETTING_RANGES

    out = {}
    for it in items:
        k, _, v = it.partition("=")
        kind = SETTING_RANGES.get(k, ("float",))[0]
        if kind == "float?" and v.lower() == "none":
            out[k] = None
        else:
            out[k] = (v.lower() in ("1", "true", "yes")) if kind == "bool" else int(v) if kind == "int" else float(v)
    return out


def main(argv=None) -> int:
    import numpy as np

    from garment_ops.body import make_body, measure, sample_betas
    from garment_ops.drape import Draper
    from garment_ops.drape.settings import DrapeSettings, settings_with
    from garment_ops.patterns import random_sample

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=3, help="samples per type (seeds 0..n-1)")
    ap.add_argument("--types", nargs="+", default=["skirt", "shirt", "kimono"])
    ap.add_argument("--resolution", choices=("coarse", "default"), default="default")
    ap.add_argument("--check-frames", type=int, default=30, help="frames of the continuation (60 per second)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a DrapeSettings override")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    settings = settings_with({**_parse_set(args.set), "equilibrium_frames": args.check_frames}, DrapeSettings())
    draper = Draper(settings)
    draper.warm_up()
    rows = {}
    cheap = min(3, args.check_frames) - 1
    for gt in args.types:
        per = []
        for i in range(args.n):
            body = make_body(sample_betas(np.random.default_rng(1000 + i)))
            sample = random_sample(gt, seed=i, measurements=measure(body), resolution=args.resolution)
            r = draper.drape(sample, body)
            tr = r.quality.equilibrium_trace
            row = {"seed": i, "status": r.status, "reason": r.reason, "frames": r.frames,
                   "drape_s": r.seconds - r.check_seconds, "check_s": r.check_seconds, "cpu_s": r.cpu_seconds,
                   "short_mean_m": tr[cheap][1] if tr else None, "short_p95_m": tr[cheap][2] if tr else None,
                   "long_s": tr[-1][0] if tr else None, "long_mean_m": tr[-1][1] if tr else None,
                   "long_p95_m": tr[-1][2] if tr else None}
            per.append(row)
            if tr:
                print(f"  {gt} #{i}: {r.status:6s} {r.reason or '':12s} drape {row['drape_s']:5.1f} wall s "
                      f"({r.cpu_seconds:.1f} CPU s with the check) {r.frames:4d} frames | "
                      f"0.05 s: mean {1e3 * row['short_mean_m']:5.1f} p95 {1e3 * row['short_p95_m']:5.1f} mm | "
                      f"{row['long_s']:.2f} s: mean {1e3 * row['long_mean_m']:5.1f} p95 {1e3 * row['long_p95_m']:5.1f} mm",
                      file=sys.stderr, flush=True)
            else:
                print(f"  {gt} #{i}: {r.status} {r.reason} (no check)", file=sys.stderr, flush=True)
        rows[gt] = per
    payload = {"resolution": args.resolution, "settings": {k: v for k, v in _parse_set(args.set).items()},
               "check_frames": args.check_frames, "types": rows}
    if args.json:
        print(json.dumps(payload, indent=2))
        return 0
    print(f"equilibrium check ({args.resolution} resolution, seeds 0..{args.n - 1}, overrides {payload['settings'] or 'none'}; "
          f"continued at dt/4; targets mean < 5 mm, p95 < 15 mm)")
    print(f"{'type':8s} {'drape wall s':>12s} {'0.05 s mean':>12s} {'p95':>6s} {'long mean':>10s} {'p95':>6s}  (mm, medians)")
    for gt, per in rows.items():
        ok = [p for p in per if p["long_mean_m"] is not None]
        if not ok:
            print(f"{gt:8s}  no drape reached the check")
            continue
        med = {k: statistics.median(p[k] for p in ok) for k in ("drape_s", "short_mean_m", "short_p95_m", "long_mean_m", "long_p95_m")}
        print(f"{gt:8s} {med['drape_s']:12.1f} {1e3 * med['short_mean_m']:12.1f} {1e3 * med['short_p95_m']:6.1f} "
              f"{1e3 * med['long_mean_m']:10.1f} {1e3 * med['long_p95_m']:6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
