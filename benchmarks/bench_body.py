"""Timings of the body shape space: ms per make_body, measure, collision_proxy.

    python benchmarks/bench_body.py [-n 50] [--json]

Prints the median of N calls each (over N sampled bodies), plus the one-off cost of
reading the shipped basis.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np


def _median_ms(fn, args_list) -> float:
    times = []
    for a in args_list:
        t = time.perf_counter()
        fn(a)
        times.append((time.perf_counter() - t) * 1000.0)
    return statistics.median(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", type=int, default=50, help="calls per timing (default 50)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    args = parser.parse_args(argv)

    from garment_ops.body import collision_proxy, girth_at, load_basis, make_body, measure, sample_betas
    from garment_ops.body.basis import load_topology

    t = time.perf_counter()
    load_basis()
    load_topology()
    load_ms = (time.perf_counter() - t) * 1000.0

    rng = np.random.default_rng(0)
    betas = [sample_betas(rng) for _ in range(args.n)]
    bodies = [make_body(b) for b in betas[:3]]  # warm-up
    measure(bodies[0])
    res = {
        "n": args.n,
        "load_basis_ms": round(load_ms, 2),
        "make_body_ms": round(_median_ms(make_body, betas), 3),
        "collision_proxy_ms": round(_median_ms(collision_proxy, [make_body(b) for b in betas]), 3),
        "measure_ms": round(_median_ms(measure, [make_body(b) for b in betas]), 3),
        "girth_at_ms": round(_median_ms(lambda b: girth_at(b, 100.0), [make_body(b) for b in betas]), 3),
    }
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"body basis load (once): {res['load_basis_ms']:.1f} ms")
        for k in ("make_body_ms", "measure_ms", "collision_proxy_ms", "girth_at_ms"):
            print(f"{k[:-3]:>16}: {res[k]:8.3f} ms  (median of {args.n})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
