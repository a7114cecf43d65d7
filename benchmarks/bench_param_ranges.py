"""Dead parameter ranges: per garment type and parameter, the share of steps that change nothing.

The protocol of :mod:`garment_ops.patterns.liveness` (issue 19): each parameter steps
through its range in ``--steps`` equal steps, the others at values drawn afresh for
each body and parameter, on ``--bodies`` sampled bodies; a step is dead when no
template vertex moves 1 mm. With ``--baseline REV`` the same protocol (this
checkout's liveness module) is applied to that revision's pattern code in the same
command, and both columns are printed.

Run: .venv/bin/python benchmarks/bench_param_ranges.py [--bodies 20] [--baseline a4001bb] [--json]
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

import baseline  # noqa: E402

LIVENESS = REPO / "garment_ops" / "patterns" / "liveness.py"


def measure(n_bodies: int, steps: int, seed: int) -> dict:
    """{type: {param: dead share}} with the garment_ops on sys.path (any revision)."""
    import numpy as np

    from garment_ops.body import make_body, measure as tape, sample_betas
    from garment_ops.patterns import GARMENTS

    spec = importlib.util.spec_from_file_location("_liveness", LIVENESS)
    live = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = live
    spec.loader.exec_module(live)
    bodies = [tape(make_body(sample_betas(np.random.default_rng([seed, i])))) for i in range(n_bodies)]
    return {t: live.dead_shares(t, bodies, np.random.default_rng([seed, 1000]), steps) for t in GARMENTS}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies", type=int, default=20, help="sampled bodies (default 20)")
    ap.add_argument("--steps", type=int, default=10, help="equal steps through each range (default 10)")
    ap.add_argument("--seed", type=int, default=0, help="seed of bodies and the other parameters")
    ap.add_argument("--baseline", metavar="REV", help="also measure this revision (e.g. a4001bb)")
    ap.add_argument("--json", action="store_true", help="print JSON")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(measure(args.bodies, args.steps, args.seed)))
        return 0
    t0 = time.perf_counter()
    cols = {"this": measure(args.bodies, args.steps, args.seed)}
    with contextlib.ExitStack() as stack:
        base = baseline.enter(stack, args.baseline)
        if base is not None:
            path, sha = base
            r = subprocess.run(
                [sys.executable, str(Path(__file__).resolve()), "--worker", "--bodies", str(args.bodies),
                 "--steps", str(args.steps), "--seed", str(args.seed)],
                env=baseline.worker_env(path), cwd=path, capture_output=True, text=True, check=True,
            )
            cols[sha] = json.loads(r.stdout)
    wall = time.perf_counter() - t0
    if args.json:
        print(json.dumps({"bodies": args.bodies, "steps": args.steps, "seed": args.seed, "wall_s": wall, "dead_share": cols}))
        return 0
    names = list(cols)
    print(f"dead steps (< 1 mm), {args.steps} steps x {args.bodies} bodies per parameter, others sampled; "
          f"{wall:.0f} s wall")
    head = "".join(f"{('baseline ' + n) if n != 'this' else 'this checkout':>18}" for n in reversed(names))
    print(f"{'type':<8}{'parameter':<16}{head}")
    for t, row in cols["this"].items():
        params = list(dict.fromkeys([*row, *(k for c in cols.values() for k in c.get(t, {}))]))
        for p in params:
            cells = "".join(
                f"{(format(cols[n][t][p] * 100, '.0f') + ' %') if p in cols[n].get(t, {}) else '-':>18}" for n in reversed(names)
            )
            print(f"{t:<8}{p:<16}{cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(baseline.run_main(main))
