"""CPU of one sketch query in process, this checkout against a baseline revision in the
same command (issue 21: <= 10 ms CPU a query on the 2-core machine).

    .venv/bin/python benchmarks/bench_sketch_query.py --mlflow-uri sqlite:////work/exp/mlflow/mlflow.db \\
        --alias candidate --baseline main

Each revision runs in its own worker process (PYTHONPATH = that checkout), the workers
taking turns (``--rounds``), on the same uploads bench_serve sends (the store's drapes
drawn at 512 px). A worker starts as a running service is (networks warm, the cache of body
surfaces full of other bodies) and times the whole query (PNG decode, ``DesignService.sketch``,
orjson of the answer) of each upload the first time (a new drawing: its predicted body is new to
the surface cache) and again (``--repeats`` passes: its surface cached), and
``normalize_user_sketch`` alone: this thread's CPU and wall apart, median and p95. It also writes what the model
answered for each upload, so the table ends with how far this checkout's answers are from
the baseline's (mean and largest vertex distance, mm).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import baseline  # noqa: E402


def worker(a) -> int:
    """In a worker: time the queries of this checkout's code, print JSON, save the answers."""
    import orjson

    import bench_serve as BS
    from garment_ops.sketch import normalize_user_sketch
    from garment_ops.sketch.io import open_image_bytes

    svc = BS.local_service(a.mlflow_uri, a.alias, a.type)
    m = svc.models.get(a.type)
    cfg, side = m.model.sketch_config(), 2 * m.model.sketch_px
    pngs = BS.sketches(a.store, a.type, a.uploads)
    # a running service's state: the networks warm, the cache of body surfaces full of
    # other bodies (so each upload's first query meets a new body, as a new drawing does)
    from garment_ops.learn.contact import body_surface

    svc.sketch(a.type, open_image_bytes(BS.sketches(a.store, a.type, a.uploads + 1)[-1], "the sketch"))
    for b in np.random.default_rng(0).uniform(-1, 1, (40, 10)):
        body_surface(b)
    norm, whole, new = {"cpu": [], "wall": []}, {"cpu": [], "wall": []}, {"cpu": [], "wall": []}
    verts = []
    for rep in range(a.repeats + 1):
        for k, png in enumerate(pngs):
            c0, t0 = time.thread_time(), time.perf_counter()
            out, _ = svc.sketch(a.type, open_image_bytes(png, "the sketch"))
            orjson.dumps(out, option=orjson.OPT_SERIALIZE_NUMPY)
            c1, t1 = time.thread_time(), time.perf_counter()
            normalize_user_sketch(open_image_bytes(png, "the sketch"), cfg, max_side=side)
            c2, t2 = time.thread_time(), time.perf_counter()
            if rep == 0:  # each upload's first query: a body the surface cache has not seen
                verts.append(np.asarray(out["mesh"]["vertices"], np.float64).reshape(-1, 3))
                new["cpu"].append(c1 - c0)
                new["wall"].append(t1 - t0)
                continue
            whole["cpu"].append(c1 - c0)
            whole["wall"].append(t1 - t0)
            norm["cpu"].append(c2 - c1)
            norm["wall"].append(t2 - t1)
    svc.close()
    np.save(a.answers, np.stack(verts))
    ms = lambda v, q: 1e3 * float(np.percentile(v, q))  # noqa: E731
    parts = (("normalise", norm), ("query, new drawing", new), ("query, again", whole))
    print(json.dumps({f"{part} {kind} {stat}": ms(d[kind], q) for part, d in parts
                      for kind in ("cpu", "wall") for stat, q in (("p50", 50), ("p95", 95))}))
    return 0


def run_worker(code: Path, a, answers: Path) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--mlflow-uri", a.mlflow_uri, "--alias", a.alias,
           "--type", a.type, "--store", a.store, "--uploads", str(a.uploads), "--repeats", str(a.repeats),
           "--answers", str(answers)]
    r = subprocess.run(cmd, env=baseline.worker_env(code), capture_output=True, text=True, cwd=str(code))
    if r.returncode != 0:
        raise SystemExit(f"worker on {code} failed:\n{r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mlflow-uri", required=True)
    p.add_argument("--alias", default="production")
    p.add_argument("--type", default="skirt")
    p.add_argument("--store", default="/work/data/train-v1-body.zarr", help="drapes to draw the uploads from")
    p.add_argument("--uploads", type=int, default=16)
    p.add_argument("--repeats", type=int, default=3, help="passes over the uploads per worker (after one warm-up)")
    p.add_argument("--rounds", type=int, default=2, help="workers per revision, taking turns")
    p.add_argument("--baseline", help="a revision to run beside this checkout (e.g. main)")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--answers", help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.worker:
        return worker(a)
    with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory(prefix="gbsq") as tmp:
        base = baseline.enter(stack, a.baseline)
        revs = [("this checkout", baseline.REPO)] + ([(f"baseline {base[1]}", base[0])] if base else [])
        rows: dict[str, list[dict]] = {name: [] for name, _ in revs}
        load = [os.getloadavg()[0]]
        for r in range(a.rounds):
            for name, code in (revs if r % 2 == 0 else revs[::-1]):
                rows[name].append(run_worker(code, a, Path(tmp) / f"{len(rows[name])}-{name[:4]}.npy"))
                load.append(os.getloadavg()[0])
        keys = list(rows[revs[0][0]][0])
        print(f"one {a.type} sketch query in process, ms (median over {a.rounds} workers of each worker's p50 / p95 "
              f"over {a.uploads} uploads x {a.repeats}); 1-min load average {min(load):.1f}..{max(load):.1f} "
              f"on {os.cpu_count()} cores")
        print(f"  {'':<30}" + "".join(f"{name:>18}" for name, _ in revs) + ("   ratio" if base else ""))
        for k in keys:
            vals = [float(np.median([w[k] for w in rows[name]])) for name, _ in revs]
            print(f"  {k:<30}" + "".join(f"{v:18.2f}" for v in vals)
                  + (f"   {vals[0] / vals[1]:5.2f}" if base and vals[1] else ""))
        if base:
            va, vb = np.load(Path(tmp) / "0-this.npy"), np.load(Path(tmp) / f"0-{revs[1][0][:4]}.npy")
            d = np.linalg.norm(va - vb, axis=-1) * 1e3
            print(f"  answers, this checkout vs the baseline: mean vertex distance median {np.median(d.mean(axis=1)):.2f} mm, "
                  f"largest {d.mean(axis=1).max():.2f} mm; farthest vertex {d.max():.2f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(baseline.run_main(main))
