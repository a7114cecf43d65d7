"""Dataset build throughput on an embedded Ray with 1 and with 2 workers.

    .venv/bin/python benchmarks/bench_dataset.py [--config configs/small.yaml] [--samples-per-type N]

Builds the same small dataset (same seed, same samples) into a fresh store once
per worker count and prints samples per minute, the scaling efficiency
(rate(2) / (2 x rate(1))) and where the workers' time went: simulation
(drape, including each worker's one-off simulator start-up), sketch rendering,
and everything else: sample specs, Ray scheduling and serialisation, store
writes, idle workers at the end of the build. Ray's own start-up is not timed.
Targets: >= 85 % scaling efficiency, < 5 % of the time outside simulation and
rendering. Timings on a shared 2-core machine are rough (other processes take
cores from the 2-worker run).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def run(config_path: str, workers: int, samples_per_type: int | None, tmp: Path) -> dict:
    import ray

    from garment_ops.dataset.config import load_config
    from workflows.build_dataset import run_build

    cfg = load_config(config_path, store=str(tmp / f"bench-{workers}.zarr"), mlflow_uri="off",
                      samples_per_type=samples_per_type, workers=workers)
    ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False,
             _temp_dir=str(tmp / "ray"))
    try:
        rep = run_build(cfg, tty=False)
    finally:
        ray.shutdown()
    d = rep.to_dict()
    n = rep.ok + rep.failed
    s = rep.seconds
    busy = workers * rep.wall_s
    return {
        "workers": workers, "samples": n, "ok": rep.ok, "failed": rep.failed, "wall_s": rep.wall_s,
        "samples_per_min": d["samples_per_min"],
        "share": {
            "drape": s.get("drape", 0.0) / busy,
            "simulator_start": (s.get("compile", 0.0) + s.get("worker_start", 0.0)) / busy,
            "sketch": s.get("sketch", 0.0) / busy,
            "spec": s.get("spec", 0.0) / busy,
            "store_writes": s.get("write", 0.0) / busy,
            "outside_sim_render": d["shares"]["outside_sim_render"],
        },
        "sum_task_s": s.get("task", 0.0),
        "cpu_per_wall": s.get("cpu", 0.0) / max(s.get("task", 0.0), 1e-9),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default=str(REPO / "configs" / "small.yaml"))
    p.add_argument("--samples-per-type", type=int, default=None)
    p.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    tmp = Path(tempfile.mkdtemp(prefix="gbench", dir="/tmp"))
    os.environ["TMPDIR"] = os.environ["RAY_TMPDIR"] = str(tmp)
    try:
        results = [run(args.config, int(w), args.samples_per_type, tmp) for w in args.workers.split(",")]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    by = {r["workers"]: r for r in results}
    eff = None
    if 1 in by and 2 in by and by[1]["samples_per_min"] > 0:
        eff = by[2]["samples_per_min"] / (2.0 * by[1]["samples_per_min"])
    if args.json:
        print(json.dumps({"results": results, "scaling_efficiency_1_to_2": eff}, indent=2))
        return 0
    print(f"dataset build benchmark: {args.config}, {results[0]['samples']} samples per run")
    print(f"{'workers':>7} {'samples/min':>12} {'wall s':>8} {'ok':>4} {'failed':>6} {'drape':>7} {'sim start':>9} "
          f"{'sketch':>7} {'spec':>6} {'writes':>7} {'outside sim+render':>19} {'task cpu/wall':>13}")
    for r in results:
        sh = r["share"]
        print(f"{r['workers']:>7} {r['samples_per_min']:>12.2f} {r['wall_s']:>8.1f} {r['ok']:>4} {r['failed']:>6} "
              f"{sh['drape']:>7.1%} {sh['simulator_start']:>9.1%} {sh['sketch']:>7.1%} {sh['spec']:>6.1%} "
              f"{sh['store_writes']:>7.1%} {sh['outside_sim_render']:>19.1%} {r['cpu_per_wall']:>13.0%}")
    if eff is not None:
        print(f"scaling efficiency 1 -> 2 workers: {eff:.1%} (target >= 85 %)")
        e_cpu = eff * by[1]["cpu_per_wall"] / max(by[2]["cpu_per_wall"], 1e-9)
        print(f"  per CPU-second the workers actually got (task cpu/wall): {e_cpu:.1%}")
    print("('task cpu/wall': CPU time of the tasks over their wall time; below 100 % when other processes take "
          "the cores, as on a shared machine)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
