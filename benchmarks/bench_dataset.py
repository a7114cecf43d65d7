"""Dataset build throughput on an embedded Ray with 1 and with 2 workers.

    .venv/bin/python benchmarks/bench_dataset.py [--config configs/small.yaml] [--samples-per-type N]
                                                 [--workers 1,2] [--rounds R] [--device cpu|cuda|auto]
                                                 [--baseline REV] [--json]

Builds the same small dataset (same seed, same samples) into a fresh store once
per worker count (``--rounds R``: R times), each build in its own process, and
prints samples per minute and per hour (wall clock), samples per core-hour
(from the CPU seconds of the build's tasks, what the samples cost whatever else
runs), drapes per core-hour (from the drapes' CPU seconds as the store recorded
them: each sample's ``drape_cpu_seconds`` stat, the ``DrapeResult.cpu_seconds``
of its drape, summed over the samples: the Ray workers' own processes are not
the driver's children, so their CPU time is read back from what each recorded),
the scaling efficiency (rate(2) / (2 x rate(1))) and where the workers' time
went: simulation (drape, including each worker's one-off simulator start-up),
sketch rendering, and everything else: sample specs, Ray scheduling and
serialisation, store writes, idle workers at the end of the build. Ray's own
start-up is not timed. Wall and CPU seconds are printed apart. A last table
gives the stored samples' quality figures (ok rate, seam gap, penetration,
strain, the equilibrium check) per type and revision side by side.
Targets: >= 85 % scaling efficiency, < 5 % of the time outside simulation and
rendering. Timings on a shared 2-core machine are rough (other processes take
cores from the 2-worker run).

``--baseline REV`` builds the same dataset with git revision REV too: REV is
checked out into a temporary worktree (removed afterwards) and, per worker
count and round, a baseline and a current build run one after the other
(alternating which goes first: A/B, B/A, ...), and each figure is printed with
its ratio current / baseline (over all rounds pooled: total samples / total
seconds).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MARK = "@@bench_dataset@@ "
"""Prefix of the build process's result line on its stdout (other output is skipped)."""
FIGURES = ("samples_per_min", "samples_per_core_hour", "drapes_per_core_hour", "wall_s", "task_cpu_s", "drape_cpu_s",
           "store_drape_cpu_s")
SUMS = ("samples", "ok", "failed", "wall_s", "sum_task_s", "task_cpu_s", "drape_cpu_s", "store_drape_cpu_s")


def store_figures(url: str) -> dict:
    """What the store recorded for its finished samples: per type the rows for
    :func:`baseline.quality_summary`, and the sum of their drapes' CPU seconds
    (``drape_cpu_seconds``; None in stores made before that stat existed)."""
    import math

    from baseline import stored_samples

    rows = stored_samples(url)
    cpu = [r["drape_cpu_s"] for per in rows.values() for r in per]
    total = sum(cpu) if all(math.isfinite(v) for v in cpu) else None
    return {"rows": {t: [{"ok": r["ok"], "quality": r["quality"]} for r in per] for t, per in rows.items()},
            "drape_cpu_s": total}


def run(config_path: str, workers: int, samples_per_type: int | None, device: str, tmp: Path) -> dict:
    from baseline import embedded_build
    from garment_ops.dataset.config import load_config

    extra = {} if device == "cpu" else {"device": device}  # a revision before the device option builds on cpu
    cfg = load_config(config_path, store=str(tmp / f"bench-{workers}.zarr"), mlflow_uri="off",
                      samples_per_type=samples_per_type, workers=workers, **extra)
    rep = embedded_build(cfg, workers, tmp)
    d = rep.to_dict()
    n = rep.ok + rep.failed
    s = rep.seconds
    busy = workers * rep.wall_s
    stored = store_figures(rep.store)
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
        "task_cpu_s": s.get("cpu"),
        "drape_cpu_s": s.get("drape_cpu"),  # absent in revisions before issue 20
        "store_drape_cpu_s": stored["drape_cpu_s"],
        "quality_rows": stored["rows"],
    }


def _build_process(code: str, config: str, workers: int, samples_per_type: int | None, device: str, tmp: str) -> int:
    """Run one build with the code at ``code`` and print its figures (one MARK line)."""
    sys.path.insert(0, code)
    os.environ["TMPDIR"] = os.environ["RAY_TMPDIR"] = tmp
    r = run(config, workers, samples_per_type, device, Path(tmp))
    sys.stdout.write(MARK + json.dumps(r) + "\n")
    return 0


def build(label: str, code: Path, config: str, workers: int, samples_per_type: int | None, device: str,
          tmp: Path) -> dict:
    """One build in a child process with PYTHONPATH=code.

    CPU seconds are the tasks' own (``time.process_time`` in each task, which the
    build code has reported since 6f32809; n/a before) and the drapes' as the
    store recorded them. The child's resource usage (``os.wait4``) is no
    substitute: Ray's worker processes do not reach it (3 of 21 CPU seconds
    seen, even with the child a subreaper)."""
    from baseline import worker_env

    cmd = [sys.executable, str(Path(__file__).resolve()), "--build-process", str(code), "--config", config,
           "--workers", str(workers), "--device", device, "--tmp", str(tmp)]
    if samples_per_type is not None:
        cmd += ["--samples-per-type", str(samples_per_type)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=worker_env(code), cwd=str(code))
    out = proc.stdout.read()
    proc.wait()
    lines = [ln for ln in out.splitlines() if ln.startswith(MARK)]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"the {label} build with {workers} worker(s) failed (exit code {proc.returncode}); "
                           "its errors are above")
    r = json.loads(lines[-1][len(MARK):])
    r["label"] = label
    return r


def pooled(builds: list[dict]) -> dict:
    """The builds of one revision and worker count as one: sums, and the rates of the sums."""
    out = {"workers": builds[0]["workers"], "label": builds[0]["label"], "builds": len(builds)}
    for k in SUMS:
        vals = [b.get(k) for b in builds]
        out[k] = None if any(v is None for v in vals) else sum(vals)
    n = out["samples"]
    out["samples_per_min"] = 60.0 * n / out["wall_s"] if out["wall_s"] else 0.0
    out["samples_per_hour"] = 60.0 * out["samples_per_min"]
    out["samples_per_core_hour"] = 3600.0 * n / out["task_cpu_s"] if out["task_cpu_s"] else None
    cpu = out["store_drape_cpu_s"]
    out["drapes_per_core_hour"] = 3600.0 * n / cpu if cpu else None
    out["cpu_per_wall"] = (out["task_cpu_s"] or 0.0) / max(out["sum_task_s"] or 0.0, 1e-9)
    return out


def _fmt(v, spec: str) -> str:
    return "n/a".rjust(int(spec.split(".")[0] or 0)) if v is None else format(v, spec)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default=str(REPO / "configs" / "small.yaml"))
    p.add_argument("--samples-per-type", type=int, default=None)
    p.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    p.add_argument("--rounds", type=int, default=1, help="builds per revision and worker count (A/B, B/A, ...)")
    p.add_argument("--device", choices=("cpu", "cuda", "auto"), default="cpu", help="the builds' device")
    p.add_argument("--baseline", metavar="REV", help="also build with git revision REV, side by side, and print ratios")
    p.add_argument("--json", action="store_true")
    p.add_argument("--build-process", metavar="CODE", help=argparse.SUPPRESS)  # internal: one build with CODE's code
    p.add_argument("--tmp", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if args.build_process:
        return _build_process(args.build_process, args.config, int(args.workers), args.samples_per_type, args.device,
                              args.tmp)
    if args.rounds < 1:
        p.error("--rounds must be at least 1")

    import contextlib

    import baseline

    config = str(Path(args.config).resolve())  # the same config file for both revisions
    tmp = Path(tempfile.mkdtemp(prefix="gbench", dir="/tmp"))
    results: list[dict] = []
    try:
        with contextlib.ExitStack() as stack:
            codes = [("current", REPO)]
            base = baseline.enter(stack, args.baseline)
            if base:
                codes = [(f"base {base[1]}", base[0]), ("current", REPO)]
            k = 0
            for w in (int(w) for w in args.workers.split(",")):
                for rnd in range(args.rounds):
                    for label, code in codes if k % 2 == 0 else codes[::-1]:  # alternate who goes first
                        print(f"  building with {label}, {w} worker(s), round {rnd + 1} ...", file=sys.stderr, flush=True)
                        r = build(label, code, config, w, args.samples_per_type, args.device, tmp / f"{len(results)}")
                        r["round"] = rnd + 1
                        results.append(r)
                    k += 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    labels = [c[0] for c in codes]  # baseline first
    for r in results:
        r["samples_per_hour"] = 60.0 * r["samples_per_min"]
    by = {}
    for r in results:
        by.setdefault((r["label"], r["workers"]), []).append(r)
    pool = {key: pooled(v) for key, v in by.items()}
    eff = {}
    for label in labels:
        one, two = pool.get((label, 1)), pool.get((label, 2))
        if one and two and one["samples_per_min"] > 0:
            eff[label] = two["samples_per_min"] / (2.0 * one["samples_per_min"])
    ratios = {}
    if args.baseline:
        for (label, w), cur in pool.items():
            if label == "current" and (labels[0], w) in pool:
                b = pool[(labels[0], w)]
                ratios[w] = {f: baseline.ratio(cur.get(f), b.get(f)) for f in FIGURES}
    quality = {}
    for t in sorted({t for r in results for t in r["quality_rows"]}):
        quality[t] = {label: baseline.quality_summary([row for r in results if r["label"] == label
                                                        for row in r["quality_rows"].get(t, [])]) for label in labels}
    if args.json:
        print(json.dumps({"results": results, "pooled": list(pool.values()), "scaling_efficiency_1_to_2": eff,
                          "ratio": ratios, "quality": quality, "baseline": args.baseline, "device": args.device},
                         indent=2))
        return 0
    print(f"dataset build benchmark: {args.config}, {results[0]['samples']} samples per build, device {args.device}; "
          "samples/min and wall s by the wall clock, drape .. writes as shares of the workers' wall time")
    print(f"{'revision':>12} {'workers':>7} {'round':>5} {'samples/min':>12} {'wall s':>8} {'ok':>4} {'failed':>6} "
          f"{'drape':>7} {'sim start':>9} {'sketch':>7} {'spec':>6} {'writes':>7} {'outside sim+render':>19} "
          f"{'task cpu/wall':>13}")
    rows = sorted(results, key=lambda r: (r["workers"], r["round"], labels.index(r["label"])))
    for r in rows:
        sh = r["share"]
        print(f"{r['label']:>12} {r['workers']:>7} {r['round']:>5} {r['samples_per_min']:>12.2f} {r['wall_s']:>8.1f} "
              f"{r['ok']:>4} {r['failed']:>6} {sh['drape']:>7.1%} {sh['simulator_start']:>9.1%} {sh['sketch']:>7.1%} "
              f"{sh['spec']:>6.1%} {sh['store_writes']:>7.1%} {sh['outside_sim_render']:>19.1%} "
              f"{r['sum_task_s'] and (r['task_cpu_s'] or 0.0) / r['sum_task_s']:>13.0%}")
    print(f"CPU and wall seconds apart{' (all rounds pooled)' if args.rounds > 1 else ''}:")
    print(f"{'revision':>12} {'workers':>7} {'wall s':>8} {'task cpu s':>10} {'drape cpu s':>11} {'samples/h':>10} "
          f"{'samples/core-h':>14} {'drapes/core-h':>13}")
    print(f"{'':>12} {'':>7} {'(wall)':>8} {'(CPU)':>10} {'(CPU,store)':>11} {'(wall)':>10} {'(task CPU)':>14} "
          f"{'(drape CPU)':>13}")
    for (label, w) in sorted(pool, key=lambda key: (key[1], labels.index(key[0]))):
        r = pool[(label, w)]
        print(f"{label:>12} {w:>7} {r['wall_s']:>8.1f} {_fmt(r['task_cpu_s'], '10.1f')} "
              f"{_fmt(r['store_drape_cpu_s'], '11.1f')} {r['samples_per_hour']:>10.0f} "
              f"{_fmt(r['samples_per_core_hour'], '14.0f')} {_fmt(r['drapes_per_core_hour'], '13.0f')}")
        if label == "current" and w in ratios:
            q = ratios[w]
            print(f"{'cur/base':>12} {w:>7} {_fmt(q['wall_s'], '8.2f')} {_fmt(q['task_cpu_s'], '10.2f')} "
                  f"{_fmt(q['store_drape_cpu_s'], '11.2f')} {_fmt(q['samples_per_min'], '10.2f')} "
                  f"{_fmt(q['samples_per_core_hour'], '14.2f')} {_fmt(q['drapes_per_core_hour'], '13.2f')}")
    for label, e in eff.items():
        one, two = pool[(label, 1)], pool[(label, 2)]
        e_cpu = e * one["cpu_per_wall"] / max(two["cpu_per_wall"], 1e-9)
        print(f"scaling efficiency 1 -> 2 workers ({label}): {e:.1%} (target >= 85 %); "
              f"per CPU-second the workers actually got (task cpu/wall): {e_cpu:.1%}")
    print("('task cpu/wall': CPU time of the tasks over their wall time; below 100 % when other processes take "
          "the cores, as on a shared machine. 'task cpu s': the tasks' own CPU seconds (process_time in each Ray "
          "task; Ray's own processes not included); 'drape cpu s': the sum of the drapes' DrapeResult.cpu_seconds "
          "as the store recorded them (drape_cpu_seconds; n/a for stores without that stat))")
    if ratios:
        print("(cur/base: current / baseline; samples/h, samples/core-h and drapes/core-h above 1 is faster)")
    print()
    baseline.print_quality(quality, "quality of the stored samples, revisions side by side:")
    return 0


if __name__ == "__main__":
    import baseline  # beside this file: the script's folder is on sys.path

    sys.exit(baseline.run_main(main))
