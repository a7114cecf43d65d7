"""Drape N random samples per garment type on random bodies and print the cost.

    python benchmarks/bench_drape.py [--n 5] [--types skirt shirt kimono] [--resolution default] [--json]

Per type: median wall seconds per drape (one process = one core; kernel
compile/load excluded and printed apart), drapes per core-hour, the share of
drapes that succeeded and the failure reasons. Samples and bodies are drawn
from seeds 0..N-1, so a run is reproducible.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    import numpy as np

    from garment_ops.body import make_body, measure, sample_betas
    from garment_ops.drape import Draper
    from garment_ops.patterns import random_sample

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5, help="samples per type")
    ap.add_argument("--types", nargs="+", default=["skirt", "shirt", "kimono"])
    ap.add_argument("--resolution", choices=("coarse", "default"), default="default")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    draper = Draper()
    t0 = time.perf_counter()
    compile_s = draper.warm_up()
    rows = {}
    for gt in args.types:
        secs, frames, reasons = [], [], Counter()
        for i in range(args.n):
            body = make_body(sample_betas(np.random.default_rng(1000 + i)))
            sample = random_sample(gt, seed=i, measurements=measure(body), resolution=args.resolution)
            r = draper.drape(sample, body)
            secs.append(r.seconds)
            frames.append(r.frames)
            reasons[r.reason or "ok"] += 1
            print(f"  {gt} #{i}: {r.status:6s} {r.reason or '':18s} {r.seconds:6.1f} s {r.frames:4d} frames "
                  f"{r.attempts} attempt(s) ({len(sample.mesh.rest_cm)} vertices)", file=sys.stderr, flush=True)
        med = statistics.median(secs)
        rows[gt] = {
            "n": args.n,
            "median_s": med,
            "mean_s": statistics.fmean(secs),
            "drapes_per_core_hour": 3600.0 / statistics.fmean(secs),
            "success_share": reasons["ok"] / args.n,
            "reasons": dict(reasons),
            "median_frames": statistics.median(frames),
        }
    payload = {"resolution": args.resolution, "compile_seconds": compile_s, "total_seconds": time.perf_counter() - t0, "types": rows}
    if args.json:
        print(json.dumps(payload, indent=2))
    else:
        print(f"drape benchmark ({args.resolution} resolution, {args.n} random samples per type, 1 core); "
              f"kernel compile/load {compile_s:.1f} s (excluded)")
        print(f"{'type':8s} {'median s':>9s} {'drapes/core-h':>14s} {'success':>8s}  reasons")
        for gt, r in rows.items():
            print(f"{gt:8s} {r['median_s']:9.1f} {r['drapes_per_core_hour']:14.0f} {100 * r['success_share']:7.0f}%  {r['reasons']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
