"""Median milliseconds per sketch for cloth-like meshes of about 1k, 5k and 15k vertices.

    python benchmarks/bench_sketch.py [--repeats 9] [--size 224] [--augment]

Runs on one core (BLAS threads pinned to 1 before numpy loads); includes
curvature, contours, visibility and drawing, i.e. the whole ``render_sketch``.
Target (issue 4): at most 150 ms per 224x224 sketch of a 5k-vertex mesh.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

import numpy as np  # noqa: E402

from garment_ops.sketch import SketchConfig, render_sketch  # noqa: E402
from garment_ops.sketch.shapes import skirt  # noqa: E402

SIZES = {"1k": (40, 25), "5k": (100, 50), "15k": (200, 75)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--size", type=int, default=224)
    ap.add_argument("--augment", action="store_true", help="time augmented sketches (seed = repeat index)")
    args = ap.parse_args()
    config = SketchConfig(size=args.size)
    print(f"sketch {args.size}x{args.size}, median of {args.repeats}, augment={args.augment}")
    for label, (n_around, n_along) in SIZES.items():
        v, f = skirt(n_around=n_around, n_along=n_along, seed=0)
        render_sketch(v, f, config)  # warm-up
        times = []
        for i in range(args.repeats):
            t0 = time.perf_counter()
            render_sketch(v, f, config, augment_seed=i if args.augment else None)
            times.append(time.perf_counter() - t0)
        print(f"{label:>4}: {len(v):6d} vertices {len(f):6d} faces  {1e3 * np.median(times):7.1f} ms/sketch")


if __name__ == "__main__":
    main()
