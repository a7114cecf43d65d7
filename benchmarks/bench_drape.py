"""Drape N random samples per garment type on random bodies and print the cost.

    python benchmarks/bench_drape.py [--n 5] [--types skirt shirt kimono] [--resolution default]
                                     [--device cpu|cuda|auto] [--baseline REV] [--json]

Per type: median CPU seconds and median wall seconds per drape (one process =
one core; kernel compile/load excluded and printed apart), drapes per core-hour
(from the mean CPU seconds: what a drape costs, whatever else runs) and drapes
per hour (from the mean wall seconds: what this machine delivered just now),
the share of drapes that succeeded and the failure reasons. Samples and bodies
are drawn from seeds 0..N-1, so a run is reproducible. On a shared machine the
two differ (1.3-2.5x seen): quote CPU seconds for the code's cost. CPU seconds
are ``time.process_time`` of the draping process (all its threads), which is
also what ``DrapeResult.cpu_seconds`` and the budgets count; ``DrapeResult.seconds``
is wall seconds. A second table gives the quality figures a speed-up must not
make worse (ok rate, seam gap, penetration, strain, the equilibrium check), per
revision side by side. ``--device cuda`` drapes on Warp's CUDA device (a GPU's
drapes per hour are then the figure to quote: CPU seconds count only the host).

``--baseline REV`` runs the same benchmark at git revision REV side by side:
REV is checked out into a temporary worktree (removed afterwards), one worker
process per revision drapes each sample, baseline and current taking turns
sample by sample (alternating which goes first) so both see the same machine
state, and each figure is printed with its ratio current / baseline. CPU
seconds are then read from /proc for the worker process around each drape, so
any revision can be the baseline (its DrapeResult need not carry cpu_seconds).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import statistics
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MARK = "@@bench_drape@@ "
"""Prefix of the worker's protocol lines on its stdout (other output is skipped)."""

FIGURES = ("median_cpu_s", "median_wall_s", "drapes_per_core_hour", "drapes_per_hour", "success_share",
           "median_frames")


# ---------------------------------------------------------------- one drape (in the code under test)


def _scene(gt: str, i: int, resolution: str):
    """Sample ``i`` of type ``gt`` and its body (:func:`baseline.scene`)."""
    import baseline  # beside this file: the script's folder is on sys.path

    return baseline.scene(gt, i, resolution)


def _row(gt: str, i: int, sample, r, wall_s: float, cpu_s: float) -> dict:
    from baseline import quality_of

    rc = getattr(r, "cpu_seconds", None)  # absent in revisions before issue 20
    return {"type": gt, "i": i, "status": r.status, "reason": r.reason, "wall_s": wall_s, "cpu_s": cpu_s,
            "result_seconds": r.seconds, "result_cpu_seconds": rc, "frames": r.frames, "attempts": r.attempts,
            "n_vertices": len(sample.mesh.rest_cm), "ok": r.status == "ok", "quality": quality_of(r.quality)}


def _draper(device: str):
    """A Draper of the code on sys.path on ``device`` (the default Draper() on cpu,
    so a revision from before the device option works as a baseline)."""
    from garment_ops.drape import Draper, DrapeSettings

    if device == "cpu":
        return Draper()
    from garment_ops.drape.device import resolve_device  # absent before issue 20: --device needs it

    return Draper(DrapeSettings(device=resolve_device(device, "--device")))


def _worker(code: str, resolution: str, device: str) -> int:
    """Serve drapes over stdin/stdout: ``{"type", "i"}`` -> "ready", then "go" -> the row."""
    sys.path.insert(0, code)

    def say(obj):
        sys.stdout.write(MARK + json.dumps(obj) + "\n")
        sys.stdout.flush()

    draper = _draper(device)
    say({"compile_s": draper.warm_up()})
    for line in sys.stdin:
        req = json.loads(line)
        sample, body = _scene(req["type"], req["i"], resolution)
        say({"ready": True})
        sys.stdin.readline()  # "go": the driver reads this process's CPU time now
        t0, c0 = time.perf_counter(), time.process_time()
        r = draper.drape(sample, body)
        say(_row(req["type"], req["i"], sample, r, time.perf_counter() - t0, time.process_time() - c0))
    return 0


class InProcess:
    """The current checkout's Draper in this process."""

    label = "current"

    def __init__(self, resolution: str, device: str):
        self.resolution = resolution
        self.draper = _draper(device)
        self.compile_s = self.draper.warm_up()

    def drape(self, gt: str, i: int) -> dict:
        sample, body = _scene(gt, i, self.resolution)
        t0, c0 = time.perf_counter(), time.process_time()
        r = self.draper.drape(sample, body)
        return _row(gt, i, sample, r, time.perf_counter() - t0, time.process_time() - c0)

    def close(self) -> None:
        pass


class Subprocess:
    """A worker process draping with the code at ``code`` (PYTHONPATH=code)."""

    def __init__(self, label: str, code: Path, resolution: str, device: str):
        from baseline import worker_env

        self.label = label
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--worker", str(code), "--resolution", resolution,
             "--device", device],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=worker_env(code), cwd=str(code))
        self.compile_s = self._read()["compile_s"]

    def _read(self) -> dict:
        for line in self.proc.stdout:
            if line.startswith(MARK):
                return json.loads(line[len(MARK):])
        raise RuntimeError(f"the {self.label} worker ended (exit code {self.proc.wait()}); its errors are above")

    def _send(self, text: str) -> None:
        self.proc.stdin.write(text + "\n")
        self.proc.stdin.flush()

    def drape(self, gt: str, i: int) -> dict:
        from baseline import proc_cpu_seconds

        self._send(json.dumps({"type": gt, "i": i}))
        self._read()  # ready: sample and body built
        c0 = proc_cpu_seconds(self.proc.pid)
        self._send("go")
        row = self._read()
        row["cpu_s_inside"] = row["cpu_s"]
        row["cpu_s"] = proc_cpu_seconds(self.proc.pid) - c0
        return row

    def close(self) -> None:
        import baseline  # beside this file: the script's folder is on sys.path

        baseline.stop_worker(self.proc)


# ---------------------------------------------------------------- figures and printing


def summarise(rows: list[dict]) -> dict:
    """Figures of one revision's drapes of one type (CPU and wall seconds apart)."""
    cpu = [r["cpu_s"] for r in rows]
    wall = [r["wall_s"] for r in rows]
    reasons = Counter(r["reason"] or "ok" for r in rows)
    return {
        "n": len(rows),
        "median_cpu_s": statistics.median(cpu),
        "mean_cpu_s": statistics.fmean(cpu),
        "median_wall_s": statistics.median(wall),
        "mean_wall_s": statistics.fmean(wall),
        "drapes_per_core_hour": 3600.0 / max(statistics.fmean(cpu), 1e-9),
        "drapes_per_hour": 3600.0 / max(statistics.fmean(wall), 1e-9),
        "cpu_per_wall": sum(cpu) / max(sum(wall), 1e-9),
        "success_share": reasons["ok"] / len(rows),
        "reasons": dict(reasons),
        "median_frames": statistics.median(r["frames"] for r in rows),
    }


def _fmt(v, spec: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a".rjust(int(spec.split(".")[0] or 0))
    return format(v, spec)


def print_table(payload: dict) -> None:
    import baseline

    revs = payload["revisions"]
    print(f"drape benchmark ({payload['resolution']} resolution, {payload['n']} random sample(s) per type, "
          f"device {payload.get('device', 'cpu')}, 1 core per drape); kernel compile/load excluded: "
          + ", ".join(f"{k} {v['compile_seconds']:.1f} s" for k, v in revs.items()))
    print(f"{'type':8s} {'revision':>12s} {'median cpu s':>12s} {'median wall s':>13s} {'drapes/core-h':>13s} "
          f"{'drapes/h':>9s} {'cpu/wall':>8s} {'success':>8s}  reasons")
    print(f"{'':8s} {'':>12s} {'(CPU)':>12s} {'(wall)':>13s} {'(CPU)':>13s} {'(wall)':>9s}")
    for gt in payload["types"]:
        for name, rev in revs.items():
            r = rev["types"][gt]
            print(f"{gt:8s} {name:>12s} {r['median_cpu_s']:12.1f} {r['median_wall_s']:13.1f} "
                  f"{r['drapes_per_core_hour']:13.0f} {r['drapes_per_hour']:9.0f} {r['cpu_per_wall']:8.0%} "
                  f"{100 * r['success_share']:7.0f}%  {r['reasons']}")
        if "ratio" in payload:
            q = payload["ratio"][gt]
            print(f"{gt:8s} {'cur/base':>12s} {_fmt(q['median_cpu_s'], '12.2f')} {_fmt(q['median_wall_s'], '13.2f')} "
                  f"{_fmt(q['drapes_per_core_hour'], '13.2f')} {_fmt(q['drapes_per_hour'], '9.2f')} {'':>8s} "
                  f"{_fmt(q['success_share'], '8.2f')}")
    if "ratio" in payload:
        print("(cur/base: current / baseline of each figure; below 1 for seconds, above 1 for drapes per hour is "
              "faster; both revisions drape each sample in turn, so they share the machine's state)")
    print("(CPU: process_time of the draping process, what budgets and DrapeResult.cpu_seconds count; "
          "wall: perf_counter, what DrapeResult.seconds counts)")
    print()
    baseline.print_quality({gt: {name: rev["quality"][gt] for name, rev in revs.items()} for gt in payload["types"]},
                           "quality of the same drapes (DrapeResult.quality), revisions side by side:")


# ---------------------------------------------------------------- main


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5, help="samples per type")
    ap.add_argument("--types", nargs="+", default=["skirt", "shirt", "kimono"])
    ap.add_argument("--resolution", choices=("coarse", "default"), default="default")
    ap.add_argument("--device", choices=("cpu", "cuda", "auto"), default="cpu",
                    help="Warp device of the drapes (cuda: a GPU; auto: cuda where Warp finds one)")
    ap.add_argument("--baseline", metavar="REV", help="also run git revision REV, side by side, and print ratios")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--worker", metavar="CODE", help=argparse.SUPPRESS)  # internal: serve drapes with CODE's code
    args = ap.parse_args(argv)
    if args.worker:
        return _worker(args.worker, args.resolution, args.device)

    import baseline

    sys.path.insert(0, str(REPO))
    from garment_ops.drape.device import resolve_device

    device = resolve_device(args.device, "--device")  # CUDA where there is none: one line (run_main), no workers
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        base = baseline.enter(stack, args.baseline)
        if base:
            runners = [Subprocess(f"base {base[1]}", base[0], args.resolution, device),
                       Subprocess("current", REPO, args.resolution, device)]
        else:
            runners = [InProcess(args.resolution, device)]
        for r in runners:
            stack.callback(r.close)
        rows = {r.label: {gt: [] for gt in args.types} for r in runners}
        k = 0
        for gt in args.types:
            for i in range(args.n):
                order = runners if k % 2 == 0 else runners[::-1]  # alternate who goes first
                k += 1
                for runner in order:
                    row = runner.drape(gt, i)
                    rows[runner.label][gt].append(row)
                    rc = row["result_cpu_seconds"]
                    print(f"  {runner.label:>12s} {gt} #{i}: {row['status']:6s} {row['reason'] or '':18s} "
                          f"cpu {row['cpu_s']:6.1f} s  wall {row['wall_s']:6.1f} s "
                          f"{'' if rc is None else f'(result: cpu {rc:.1f} s) '}{row['frames']:4d} frames "
                          f"{row['attempts']} attempt(s) ({row['n_vertices']} vertices)", file=sys.stderr, flush=True)
        revs = {r.label: {"compile_seconds": r.compile_s, "types": {gt: summarise(rows[r.label][gt]) for gt in args.types},
                          "quality": {gt: baseline.quality_summary(rows[r.label][gt]) for gt in args.types},
                          "samples": rows[r.label]} for r in runners}
    payload = {"resolution": args.resolution, "n": args.n, "types": args.types, "device": device, "revisions": revs,
               "total_seconds": time.perf_counter() - t0}
    if args.baseline:
        base, cur = revs[runners[0].label]["types"], revs["current"]["types"]
        payload["baseline"] = {"rev": args.baseline, "label": runners[0].label}
        payload["ratio"] = {gt: {f: baseline.ratio(cur[gt][f], base[gt][f]) for f in FIGURES} for gt in args.types}
    if args.json:
        print(json.dumps(payload, indent=2))
    else:
        print_table(payload)
    return 0


if __name__ == "__main__":
    import baseline  # beside this file: the script's folder is on sys.path

    sys.exit(baseline.run_main(main))
