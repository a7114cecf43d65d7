"""Cost of pattern samples and of the `garment pattern` / `garment body` commands.

Run: .venv/bin/python benchmarks/bench_patterns.py [--n 50]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=50, help="samples per type and resolution")
    args = ap.parse_args()

    from garment_ops.body import make_body, measure, sample_betas
    from garment_ops.patterns import GARMENTS, random_sample, template
    from garment_ops.patterns.export import spec

    bodies = [measure(make_body(sample_betas(np.random.default_rng(i)))) for i in range(args.n)]
    print(f"{'type':<8}{'resolution':<11}{'vertices':>9}{'template build':>16}{'sample (median)':>17}{'json spec':>11}")
    for name in GARMENTS:
        for res in ("coarse", "default"):
            t0 = time.perf_counter()
            tpl = template(name, res)
            t_tpl = time.perf_counter() - t0
            times, tj = [], []
            for i in range(args.n):
                t0 = time.perf_counter()
                s = random_sample(name, i, bodies[i], res)
                times.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                spec(s)
                tj.append(time.perf_counter() - t0)
            print(f"{name:<8}{res:<11}{tpl.n_vertices:>9}{t_tpl * 1e3:>13.0f} ms{np.median(times) * 1e3:>14.1f} ms{np.median(tj) * 1e3:>8.1f} ms")

    # the commands end to end (process start, imports, all files written)
    with tempfile.TemporaryDirectory() as tmp:
        for cmd in (
            ["pattern", "shirt", "--seed", "1", "--out", f"{tmp}/p"],
            ["pattern", "skirt", "--seed", "1", "--resolution", "coarse", "--out", f"{tmp}/q"],
            ["body", "--seed", "1", "--out", f"{tmp}/b.obj"],
        ):
            ts = []
            for _ in range(3):
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "garment_ops.cli", *cmd], cwd=REPO, check=True, capture_output=True)
                ts.append(time.perf_counter() - t0)
            print(f"garment {' '.join(cmd[:2]):<16} {np.median(ts):.2f} s wall (median of 3, process start included)")


if __name__ == "__main__":
    main()
