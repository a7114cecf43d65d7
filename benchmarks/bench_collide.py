"""Collision work and model builds per drape, this checkout against a baseline revision.

    python benchmarks/bench_collide.py [--baseline 4a77118] [--n 1] [--types skirt shirt kimono]
                                       [--resolutions coarse default] [--json]

For each type and resolution, samples 0..N-1 (seeded PatternSamples on seeded
bodies, as bench_drape draws them) are draped by two worker processes, one with
the baseline's code (a temporary git worktree on PYTHONPATH) and one with this
checkout's, taking turns sample by sample (alternating who goes first) so both
see the same machine state. Per drape it prints CPU seconds (the worker's
``time.process_time``) and wall seconds apart, their ratio current / baseline,
and the CPU shares of

- untangling: edge-face untangling (Style3D's ``solve_untangling_kernel`` and
  its edge-face broad phase ``aabb_vs_aabb_kernel``) plus, where there is one,
  the tangle test that gates it (``garment_ops.drape.tangle.TangleTest``);
- body: the body collision (``newton.CollisionPipeline.collide``, or
  ``garment_ops.drape.contacts.BodyContacts.collide``);
- builds: ``Draper._build`` plus in-place material changes
  (``garment_ops.drape.material_switch.set_material``), with their count;

and the quality figures of both side by side. The shares come from timing
wrappers (``warp.launch`` and the functions above), which add ~1 us per launch
to both revisions alike.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MARK = "@@bench_collide@@ "
UNTANGLE_KERNELS = ("solve_untangling_kernel", "aabb_vs_aabb_kernel")
QUALITY = ("seam_gap_m", "max_penetration_m", "inside_fraction", "strain_p99", "strain_max", "compression_p01",
           "mean_speed", "equilibrium_mean_m", "equilibrium_p95_m", "equilibrium_max_m")


# ---------------------------------------------------------------- worker (the code under test)


class _Profile:
    """CPU seconds spent in the untangling, body-collision and build parts of a drape."""

    def __init__(self):
        self.parts = {"untangle": 0.0, "body": 0.0, "build": 0.0}
        self.builds = 0

    def add(self, part: str, seconds: float) -> None:
        self.parts[part] += seconds

    def reset(self) -> None:
        self.parts = dict.fromkeys(self.parts, 0.0)
        self.builds = 0


def _install(prof: _Profile) -> None:
    """Timing wrappers on whichever of the profiled functions this revision has."""
    import importlib

    import warp as wp

    launch = wp.launch

    def timed_launch(kernel, *a, **k):
        if getattr(kernel, "key", None) in UNTANGLE_KERNELS:
            c = time.process_time()
            try:
                return launch(kernel, *a, **k)
            finally:
                prof.add("untangle", time.process_time() - c)
        return launch(kernel, *a, **k)

    wp.launch = timed_launch

    def wrap(owner, name: str, part: str, count: bool = False) -> None:
        f = getattr(owner, name, None)
        if f is None:
            return

        def timed(*a, **k):
            c = time.process_time()
            try:
                return f(*a, **k)
            finally:
                prof.add(part, time.process_time() - c)
                prof.builds += count

        setattr(owner, name, timed)

    import newton

    from garment_ops.drape import draper

    wrap(newton.CollisionPipeline, "collide", "body")
    wrap(draper.Draper, "_build", "build", count=True)
    wrap(draper, "set_material", "build")  # draper's own name for it (absent in older revisions)
    for mod, cls, part in (("garment_ops.drape.tangle", "TangleTest", "untangle"),
                           ("garment_ops.drape.contacts", "BodyContacts", "body")):
        try:
            owner = getattr(importlib.import_module(mod), cls)
        except (ImportError, AttributeError):
            continue
        wrap(owner, "__call__" if part == "untangle" else "collide", part)


def _scene(gt: str, i: int, resolution: str):
    """Sample ``i`` of type ``gt`` and its body (:func:`baseline.scene`)."""
    import baseline  # beside this file: the script's folder is on sys.path

    return baseline.scene(gt, i, resolution)


def _worker(code: str) -> int:
    """Serve drapes over stdin/stdout: ``{"type", "i", "resolution"}`` -> one row per line."""
    sys.path.insert(0, code)
    prof = _Profile()
    _install(prof)
    from garment_ops.drape import Draper

    def say(obj):
        sys.stdout.write(MARK + json.dumps(obj) + "\n")
        sys.stdout.flush()

    draper = Draper()
    say({"compile_s": draper.warm_up()})
    for line in sys.stdin:
        req = json.loads(line)
        sample, body = _scene(req["type"], req["i"], req["resolution"])
        prof.reset()
        t0, c0 = time.perf_counter(), time.process_time()
        r = draper.drape(sample, body)
        cpu, wall = time.process_time() - c0, time.perf_counter() - t0
        q = {k: getattr(r.quality, k, None) for k in QUALITY}
        say({"status": r.status, "reason": r.reason, "frames": r.frames, "attempts": r.attempts, "cpu_s": cpu,
             "wall_s": wall, "shares": {k: v / max(cpu, 1e-9) for k, v in prof.parts.items()},
             "builds": prof.builds, "quality": q, "n_vertices": len(sample.mesh.rest_cm),
             "verts": None if r.verts is None else r.verts.astype(float).round(7).tolist()})
    return 0


# ---------------------------------------------------------------- driver


class Worker:
    def __init__(self, label: str, code: Path):
        from baseline import worker_env

        self.label = label
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker", str(code)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     env=worker_env(code), cwd=str(code))
        self.compile_s = self._read()["compile_s"]

    def _read(self) -> dict:
        for line in self.proc.stdout:
            if line.startswith(MARK):
                return json.loads(line[len(MARK):])
        raise RuntimeError(f"the {self.label} worker ended (exit code {self.proc.wait()}); its errors are above")

    def drape(self, gt: str, i: int, resolution: str) -> dict:
        self.proc.stdin.write(json.dumps({"type": gt, "i": i, "resolution": resolution}) + "\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        import baseline  # beside this file: the script's folder is on sys.path

        baseline.stop_worker(self.proc)


def _g(v) -> str:
    return "n/a" if v is None else f"{v:.4g}"


def print_rows(rows: list[dict], labels: list[str]) -> None:
    base, cur = labels
    print(f"{'sample':18s} {'rev':>12s} {'status':>8s} {'frames':>6s} {'cpu s':>7s} {'wall s':>7s} "
          f"{'untangle':>8s} {'body':>6s} {'builds':>6s} {'n':>2s}")
    for row in rows:
        for lab in labels:
            r = row[lab]
            sh = r["shares"]
            print(f"{row['name']:18s} {lab:>12s} {r['status']:>8s} {r['frames']:6d} {r['cpu_s']:7.2f} {r['wall_s']:7.2f} "
                  f"{sh['untangle']:8.1%} {sh['body']:6.1%} {sh['build']:6.1%} {r['builds']:2d}")
        print(f"{row['name']:18s} {'cur/base':>12s} {'':>8s} {'':>6s} {row['ratio_cpu']:7.2f} {row['ratio_wall']:7.2f}")
    print()
    print(f"{'sample':18s} {'figure':>20s} {base:>12s} {cur:>12s}")
    for row in rows:
        print(f"{row['name']:18s} {'max vertex diff m':>20s} {'':>12s} {_g(row['max_vertex_diff_m']):>12s}")
        for k in QUALITY:
            a, b = row[base]["quality"].get(k), row[cur]["quality"].get(k)
            print(f"{row['name']:18s} {k:>20s} {_g(a):>12s} {_g(b):>12s}")
    tb = sum(row[base]["cpu_s"] for row in rows)
    tc = sum(row[cur]["cpu_s"] for row in rows)
    wb = sum(row[base]["wall_s"] for row in rows)
    wc = sum(row[cur]["wall_s"] for row in rows)
    print(f"\nall drapes: CPU {tb:.1f} s -> {tc:.1f} s ({tb / max(tc, 1e-9):.2f}x), "
          f"wall {wb:.1f} s -> {wc:.1f} s ({wb / max(wc, 1e-9):.2f}x)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", metavar="REV", default="4a77118", help="git revision to compare with")
    ap.add_argument("--n", type=int, default=1, help="samples per type and resolution")
    ap.add_argument("--types", nargs="+", default=["skirt", "shirt", "kimono"])
    ap.add_argument("--resolutions", nargs="+", choices=("coarse", "default"), default=["coarse", "default"])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--worker", metavar="CODE", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return _worker(args.worker)

    import baseline
    import numpy as np

    rows = []
    with contextlib.ExitStack() as stack:
        base_path, sha = baseline.enter(stack, args.baseline)
        workers = [Worker(f"base {sha}", base_path), Worker("current", REPO)]
        for w in workers:
            stack.callback(w.close)
        labels = [w.label for w in workers]
        k = 0
        for res in args.resolutions:
            for gt in args.types:
                for i in range(args.n):
                    row = {"name": f"{gt}/{res}#{i}"}
                    for w in (workers if k % 2 == 0 else workers[::-1]):
                        row[w.label] = w.drape(gt, i, res)
                        r = row[w.label]
                        print(f"  {w.label:>12s} {row['name']}: {r['status']} cpu {r['cpu_s']:.1f} s wall {r['wall_s']:.1f} s",
                              file=sys.stderr, flush=True)
                    k += 1
                    va, vb = (row[lab].pop("verts") for lab in labels)
                    row["max_vertex_diff_m"] = (None if va is None or vb is None or len(va) != len(vb)
                                                else float(np.abs(np.subtract(va, vb)).max()))
                    row["ratio_cpu"] = row["current"]["cpu_s"] / max(row[labels[0]]["cpu_s"], 1e-9)
                    row["ratio_wall"] = row["current"]["wall_s"] / max(row[labels[0]]["wall_s"], 1e-9)
                    rows.append(row)
    if args.json:
        print(json.dumps({"labels": labels, "rows": rows}, indent=2))
    else:
        print_rows(rows, labels)
    return 0


if __name__ == "__main__":
    import baseline  # beside this file: the script's folder is on sys.path

    sys.exit(baseline.run_main(main))
