"""Estimate how long a build config takes, from a short real build of it.

    .venv/bin/python benchmarks/estimate_build.py CONFIG [--samples 2] [--workers 2] [--cores 2,16,64] [--json]

Builds the first ``--samples`` samples per type of CONFIG (the same seed, body
sampling, resolution, budgets and drape settings; the store a temporary one,
MLflow off) with ``garment dataset build``'s code (``workflows.build_dataset.run_build``
on an embedded Ray with ``--workers`` CPUs), reads back what the store recorded
per sample, and prints per type: the drapes' CPU seconds (each sample's
``drape_cpu_seconds``, its ``DrapeResult.cpu_seconds``, retries included),
drapes per CPU-second, the ok rate; then the time of the whole config
(``samples_per_type`` x types) on each of ``--cores``.

The extrapolation's assumption, printed with it: Ray runs one drape task per
core and tasks scale per core (a cluster of C cores does C drapes at a time),
so the build takes

    sum over types of samples_per_type x (drape CPU s + other task CPU s + overhead s) / C
    + one simulator start-up per worker

where "other task CPU" is the task's time outside its drape (spec, sketches, store
writes; wall seconds, so at most their CPU), "overhead" the measured per-task wall time outside the tasks (Ray
scheduling, serialisation, the short build's idle tail: an upper bound) and the
start-up the workers' measured kernel load. Two columns: every task with a whole
core (CPU seconds, what a dedicated machine gives) and at the CPU share the
tasks got in this run (cpu/wall: a machine as busy as this one was). Two
simulations side by side on a 2-core machine each cost ~16 % more CPU than
alone (shared caches): measure with ``--workers 2`` for a 2-core estimate.
A short build is a small sample of drapes: the spread between types and the ok
rate say how far to trust it.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # and the script's folder is on sys.path: baseline.py beside it


def short_build(config_path: str, samples: int, workers: int, tmp: Path) -> dict:
    """Build ``samples`` per type of the config into a store under ``tmp``; the
    build report's figures and the store's per-sample stats, by type."""
    from baseline import embedded_build, stored_samples
    from garment_ops.dataset.config import load_config

    full = load_config(config_path)
    cfg = load_config(config_path, store=str(tmp / "estimate.zarr"), mlflow_uri="off", samples_per_type=samples,
                      workers=workers)
    rep = embedded_build(cfg, workers, tmp)
    rows = stored_samples(rep.store)
    types = {t: {"n": len(rows.get(t, [])), "ok": sum(r["ok"] for r in rows.get(t, [])),
                 **{k: [r[k] for r in rows.get(t, [])] for k in ("drape_cpu_s", "drape_wall_s", "compile_s")}}
             for t in cfg.garment_types}
    s = rep.seconds
    return {"config": full.to_dict(), "samples": samples, "workers": workers, "wall_s": rep.wall_s,
            "tasks": rep.ok + rep.failed, "task_wall_s": s.get("task", 0.0), "task_cpu_s": s.get("cpu", 0.0),
            "drape_cpu_s": s.get("drape_cpu", 0.0), "startup_s": s.get("compile", 0.0) + s.get("worker_start", 0.0),
            "other_s": s.get("spec", 0.0) + s.get("sketch", 0.0) + s.get("write", 0.0), "types": types}


def estimate(m: dict, cores: list[int]) -> dict:
    """Per-type rates and the full config's hours on each core count (see the module docstring)."""
    n_tasks = max(m["tasks"], 1)
    # the tasks' spec, sketch and write seconds (wall: at most their CPU on a busy machine); not "task CPU minus
    # drape CPU", which holds each worker's one-off kernel load, counted apart as the start-up
    other_cpu = m["other_s"] / n_tasks
    overhead = max(0.0, m["workers"] * m["wall_s"] - m["task_wall_s"]) / n_tasks
    startup = m["startup_s"] / max(1, m["workers"])
    share = m["task_cpu_s"] / m["task_wall_s"] if m["task_wall_s"] > 0 else 1.0
    per = m["config"]["samples_per_type"]
    rows, core_s, core_s_busy = {}, 0.0, 0.0
    for t, r in m["types"].items():
        cpu = [v for v in r["drape_cpu_s"] if math.isfinite(v)]
        mean = statistics.fmean(cpu) if cpu else math.nan
        rows[t] = {"n": r["n"], "ok_rate": r["ok"] / r["n"] if r["n"] else math.nan, "mean_drape_cpu_s": mean,
                   "median_drape_cpu_s": statistics.median(cpu) if cpu else math.nan,
                   "max_drape_cpu_s": max(cpu) if cpu else math.nan,
                   "drapes_per_cpu_s": 1.0 / mean if cpu and mean > 0 else math.nan,
                   "task_s": mean + other_cpu + overhead}
        core_s += per * (mean + other_cpu + overhead)
        core_s_busy += per * ((mean + other_cpu) / max(share, 1e-9) + overhead)
    total = per * len(m["types"])
    hours = {c: {"cpu_bound_h": (core_s / c + startup) / 3600.0, "at_this_share_h": (core_s_busy / c + startup) / 3600.0}
             for c in cores}
    return {"types": rows, "samples_total": total, "other_task_cpu_s": other_cpu, "overhead_s": overhead,
            "startup_s": startup, "cpu_share": share, "core_hours": core_s / 3600.0, "hours": hours}


def print_estimate(path: str, m: dict, e: dict) -> None:
    c = m["config"]
    print(f"estimate of {path}: {c['samples_per_type']} samples per type x {len(m['types'])} types = "
          f"{e['samples_total']} samples, {c['resolution']} resolution, time_budget_s {c['time_budget_s']} (CPU), "
          f"retry_gentler {c['retry_gentler']}, device {c.get('device', 'cpu')}")
    print(f"from a short build: {m['samples']} sample(s) per type on {m['workers']} worker(s), {m['wall_s']:.1f} wall s, "
          f"tasks' CPU {m['task_cpu_s']:.1f} s of {m['task_wall_s']:.1f} task wall s (cpu/wall {e['cpu_share']:.0%})")
    print(f"{'type':8s} {'n':>3s} {'ok':>5s} {'drape CPU s':>11s} {'median':>7s} {'max':>7s} {'drapes/CPU-s':>12s} "
          f"{'task s':>7s}")
    print(f"{'':8s} {'':>3s} {'':>5s} {'(mean)':>11s} {'(CPU)':>7s} {'(CPU)':>7s} {'':>12s} {'(model)':>7s}")
    for t, r in e["types"].items():
        print(f"{t:8s} {r['n']:>3d} {r['ok_rate']:>5.0%} {r['mean_drape_cpu_s']:>11.1f} {r['median_drape_cpu_s']:>7.1f} "
              f"{r['max_drape_cpu_s']:>7.1f} {r['drapes_per_cpu_s']:>12.3f} {r['task_s']:>7.1f}")
    print(f"per task besides its drape: {e['other_task_cpu_s']:.2f} s (spec, sketches, writes; wall) + "
          f"{e['overhead_s']:.2f} s outside the tasks (Ray, idle tail); one start-up per worker "
          f"{e['startup_s']:.1f} s; the whole config {e['core_hours']:.2f} core-hours")
    print(f"{'cores':>6s} {'hours, a core per task':>23s} {'hours at this cpu/wall':>23s}")
    for cores, h in e["hours"].items():
        print(f"{cores:>6d} {h['cpu_bound_h']:>23.2f} {h['at_this_share_h']:>23.2f}")
    print("(assumption: one drape task per core and tasks scale per core (Ray); time = samples x (drape CPU + other "
          "task CPU + per-task overhead) / cores + one start-up per worker. Measured on this machine's cores: "
          "other CPUs differ)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", help="a build config (YAML or JSON)")
    ap.add_argument("--samples", type=int, default=2, help="samples per type of the short build")
    ap.add_argument("--workers", type=int, default=2, help="CPUs of the short build's embedded Ray")
    ap.add_argument("--cores", default="2,16,64", help="comma-separated core counts to extrapolate to")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.samples < 1 or args.workers < 1:
        ap.error("--samples and --workers must be at least 1")
    try:
        cores = [int(c) for c in args.cores.split(",")]
    except ValueError:
        ap.error(f"--cores must be comma-separated integers, got {args.cores!r}")
    from garment_ops.errors import GarmentError

    tmp = Path(tempfile.mkdtemp(prefix="gestimate", dir="/tmp"))
    try:
        m = short_build(args.config, args.samples, args.workers, tmp)
    except GarmentError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    e = estimate(m, cores)
    if args.json:
        print(json.dumps({"measured": m, "estimate": e}, indent=2))
    else:
        print_estimate(args.config, m, e)
    return 0


if __name__ == "__main__":
    sys.exit(main())
