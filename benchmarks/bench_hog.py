"""Milliseconds per 224 x 224 sketch of HOG: scikit-image's against the numpy one.

    python benchmarks/bench_hog.py [--store ../shared/datasets/train-v2.zarr] [--n 60] [--repeats 5] [--json]

One core (BLAS threads pinned to 1 before numpy loads). On ``--n`` real sketches
(the clean views of the first ok drapes, spread over the store's types):

- one query at a time, as the service sees it: ``hog_descriptor_skimage`` and
  ``hog_descriptor`` called in turn on each sketch (so both meet the same load on
  a shared machine), median over sketches x ``--repeats`` of CPU and wall ms;
- a batch, as training sees it: ``hog_descriptors`` of all ``--n`` at once,
  median over ``--repeats`` of CPU and wall ms divided by ``--n``;
- the largest |numpy - scikit-image| over the descriptors.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

import numpy as np  # noqa: E402

DEFAULT_STORE = Path(__file__).resolve().parents[2] / "shared" / "datasets" / "train-v2.zarr"


def load_sketches(store: str, n: int) -> np.ndarray:
    """(n, S, S) uint8 clean sketches of the first ok drapes, round-robin over the types."""
    from garment_ops.dataset.store import open_root

    root = open_root(store, "r")
    groups = sorted(k for k, _ in root.groups())
    ok = {t: np.flatnonzero(root[t]["status"][:] == 1) for t in groups}
    out = []
    for i in range(n):
        t = groups[i % len(groups)]
        out.append(root[t]["sketches"][int(ok[t][i // len(groups)]), 0])
    return np.stack(out)


def timed(f, *args) -> tuple[float, float]:
    """(CPU s, wall s) of one call."""
    c0, w0 = time.process_time(), time.perf_counter()
    f(*args)
    return time.process_time() - c0, time.perf_counter() - w0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", default=str(DEFAULT_STORE))
    ap.add_argument("--n", type=int, default=60, help="sketches")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    from garment_ops.sketch.hog import hog_descriptor, hog_descriptor_skimage, hog_descriptors

    sk = load_sketches(args.store, args.n)
    hog_descriptor(sk[0]), hog_descriptor_skimage(sk[0])  # warm-up (imports, first calls)
    one = {"skimage": [], "numpy": []}
    for _ in range(args.repeats):
        for im in sk:
            one["skimage"].append(timed(hog_descriptor_skimage, im))
            one["numpy"].append(timed(hog_descriptor, im))
    batch = [timed(hog_descriptors, sk) for _ in range(args.repeats)]

    def ms(pairs, per=1) -> dict:
        a = np.asarray(pairs) * 1e3 / per
        return {"cpu_ms": float(np.median(a[:, 0])), "wall_ms": float(np.median(a[:, 1]))}

    ours = hog_descriptors(sk)
    ref = np.stack([hog_descriptor_skimage(im) for im in sk])
    out = {
        "store": args.store, "sketches": int(len(sk)), "size": list(sk.shape[1:]), "repeats": args.repeats,
        "one_at_a_time": {k: ms(v) for k, v in one.items()},
        "batch_numpy": ms(batch, per=len(sk)),
        "max_abs_diff": float(np.abs(ours - ref).max()),
    }
    o = out["one_at_a_time"]
    out["speedup_one_cpu"] = o["skimage"]["cpu_ms"] / o["numpy"]["cpu_ms"]
    out["speedup_one_wall"] = o["skimage"]["wall_ms"] / o["numpy"]["wall_ms"]
    print(json.dumps(out, indent=1) if args.json else _table(out, sk, args), flush=True)
    return 0


def _table(out: dict, sk, args) -> str:
    """The human summary of ``out``."""
    o = out["one_at_a_time"]
    rows = [(label, r) for label, r in (("skimage, one at a time", o["skimage"]), ("numpy, one at a time", o["numpy"]),
                                        (f"numpy, batch of {len(sk)}", out["batch_numpy"]))]
    return "\n".join([
        f"HOG of {len(sk)} real {sk.shape[1]}x{sk.shape[2]} sketches from {args.store}, "
        f"median of {args.repeats} x {len(sk)} (one at a time) / {args.repeats} (batch); ms per sketch",
        f"{'':24s}{'CPU ms':>9s}{'wall ms':>9s}",
        *(f"{label:24s}{r['cpu_ms']:9.2f}{r['wall_ms']:9.2f}" for label, r in rows),
        f"speed-up one at a time: {out['speedup_one_cpu']:.1f}x CPU, {out['speedup_one_wall']:.1f}x wall; "
        f"max |numpy - skimage| {out['max_abs_diff']:.2g}",
    ])


if __name__ == "__main__":
    raise SystemExit(main())
