"""Where a drape's CPU goes, this checkout against a baseline revision (issue 20's profile table).

    python benchmarks/bench_profile.py [--baseline 4a77118] [--types skirt] [--i 0]
                                       [--resolutions coarse default] [--json]

For each type and resolution, sample ``i`` (seeded as bench_drape draws it) is draped by two
worker processes, the baseline's code (a temporary git worktree) and this checkout's, one
after the other; each drapes the sample once untimed first (lazy kernels, first loads). Each worker times every ``warp.launch`` by kernel name (``time.process_time``
around it: Warp's CPU kernels run in the calling thread, so that is the kernel plus its
launch overhead), Style3D's host-side PCG dot products and the model builds, and sorts them
into the issue's rows:

- PCG linear solve: the matrix-vector, preconditioner, CG step and direction kernels and the
  dot products;
- self-collision forces: vertex-face and edge-edge contact forces, and of them the edge-face
  untangling (its kernel, its broad phase and our tangle test);
- self-collision broad phase: the vertex-triangle and edge-edge BVH queries and their AABBs;
- body collision: contact detection (Newton's CollisionPipeline, or our BodyContacts kernel)
  and the body-contact forces;
- model builds: ``Draper._build`` and in-place material changes.

Kernels can only be timed one launch at a time when the steps are not replayed, so this
checkout's shares come from a drape with ``replay=False``; the same drape replayed (the
default) gives the real CPU per drape and per frame and the Python launches per frame that
are left (graph replays count as launches). Both revisions run with a timing wrapper of ~1 us
per launch.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MARK = "@@bench_profile@@ "
ROWS = {
    "pcg": ("ell_mat_vec_mul_add_kernel", "array_mul_kernel", "step_cg_kernel", "update_cg_direction_kernel",
            "hessian_multiply_kernel", "prepare_jacobi_preconditioner_kernel", "eval_residual_kernel_with_additional_Ax",
            "array_inner", "cpu_dot_kernel"),
    "untangle": ("solve_untangling_kernel", "aabb_vs_aabb_kernel", "crossing_kernel"),
    "self_forces": ("handle_edge_edge_contacts_kernel", "handle_vertex_triangle_contacts_kernel"),
    "broad_phase": ("edge_vs_edge_kernel", "triangle_vs_point_kernel", "compute_tri_aabbs_kernel",
                    "compute_edge_aabbs_kernel"),
    "body": ("body_contact_kernel", "eval_body_contact_kernel", "CollisionPipeline.collide"),
    "build": ("Draper._build", "set_material"),
}
LABELS = {"pcg": "PCG linear solve", "self_forces": "self-collision forces (besides untangling)",
          "untangle": "edge-face untangling (+ broad phase, test)",
          "broad_phase": "self-collision broad phase", "body": "body collision (detection + forces)",
          "build": "model builds", "other": "everything else"}


def _row_of(name: str) -> str:
    for row, keys in ROWS.items():
        if any(name == k or name.endswith("_" + k) or name.endswith("." + k) for k in keys):
            return row
    return "other"


def _install(times: Counter, launches: Counter) -> None:
    """Timing wrappers on warp.launch, the PCG dot product and the builds (those that exist).
    A call inside another timed call counts for the outer one only (a build's kernels are the
    build's); ``launches`` counts every kernel launch and graph replay."""
    import importlib

    import warp as wp

    depth = [0]

    def timed(f, name_of, launch: bool = False):
        def run(*a, **k):
            if launch:
                launches["n"] += 1
            if depth[0]:
                return f(*a, **k)
            depth[0] += 1
            c = time.process_time()
            try:
                return f(*a, **k)
            finally:
                depth[0] -= 1
                times[name_of(a, k)] += time.process_time() - c
        return run

    wp.launch = timed(wp.launch, lambda a, k: getattr(a[0] if a else k.get("kernel"), "key", "kernel"),
                      launch=True)
    wp.capture_launch = timed(wp.capture_launch, lambda a, k: "graph replay", launch=True)
    for mod, owner, name in (("newton._src.solvers.style3d.linear_solver", None, "array_inner"),
                             ("newton", "CollisionPipeline", "collide"),
                             ("garment_ops.drape.draper", "Draper", "_build"),
                             ("garment_ops.drape.draper", None, "set_material")):
        try:
            target = importlib.import_module(mod)
            target = getattr(target, owner) if owner else target
            f = getattr(target, name)
        except (ImportError, AttributeError):
            continue
        label = f"{owner}.{name}" if owner else name
        setattr(target, name, timed(f, lambda a, k, label=label: label))


def _worker(code: str) -> int:
    sys.path.insert(0, code)
    times: Counter = Counter()
    launches: Counter = Counter()
    _install(times, launches)
    import baseline  # beside this file

    from garment_ops.drape import Draper
    from garment_ops.drape.settings import DrapeSettings

    draper = Draper()
    draper.warm_up()
    replayable = any(f.name == "replay" for f in dataclasses.fields(DrapeSettings))
    warm = set()
    for line in sys.stdin:
        req = json.loads(line)
        sample, body = baseline.scene(req["type"], req["i"], req["resolution"])
        if req["resolution"] not in warm:  # first uses (lazy kernels, loads) out of the timed drapes
            warm.add(req["resolution"])
            draper.drape(sample, body)
        out = {}
        for mode in (["stepped", "replayed"] if replayable else ["stepped"]):
            s = DrapeSettings(replay=(mode == "replayed")) if replayable else DrapeSettings()
            times.clear()
            launches.clear()
            c0, t0 = time.process_time(), time.perf_counter()
            r = draper.drape(sample, body, settings=s)
            cpu, wall = time.process_time() - c0, time.perf_counter() - t0
            rows = Counter()
            for name, v in times.items():
                rows[_row_of(name)] += v
            rows["other"] += max(0.0, cpu - sum(times.values()))
            out[mode] = {"status": r.status, "attempts": r.attempts, "frames": r.frames, "cpu_s": cpu, "wall_s": wall,
                         "shares": {k: v / max(cpu, 1e-9) for k, v in rows.items()},
                         "launches_per_frame": launches["n"] / max(r.frames, 1), "n_vertices": len(sample.mesh.rest_cm)}
        sys.stdout.write(MARK + json.dumps(out) + "\n")
        sys.stdout.flush()
    return 0


def _run(code: Path, jobs: list[dict]) -> list[dict]:
    import baseline

    proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker", str(code)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            env=baseline.worker_env(code), cwd=str(code))
    out = []
    try:
        for job in jobs:
            proc.stdin.write(json.dumps(job) + "\n")
            proc.stdin.flush()
            for line in proc.stdout:
                if line.startswith(MARK):
                    out.append(json.loads(line[len(MARK):]))
                    break
            else:
                raise RuntimeError(f"the worker for {code} ended (exit code {proc.wait()}); its errors are above")
            print(f"  {code.name}: {job} done", file=sys.stderr, flush=True)
    finally:
        baseline.stop_worker(proc)
    return out


def print_table(cols: list[tuple[str, dict]]) -> None:
    w = 22
    print(f"{'':44s}" + "".join(f"{name:>{w}s}" for name, _ in cols))

    def line(label, fn):
        print(f"{label:44s}" + "".join(f"{fn(c):>{w}s}" for _, c in cols))

    line("simulated vertices", lambda c: str(c["stepped"]["n_vertices"]))
    line("status, attempts (stepped / as built)", lambda c: " / ".join(
        f"{m['status']} {m['attempts']}" for m in (c["stepped"], c.get("replayed", c["stepped"]))))
    line("frames", lambda c: str(c["stepped"]["frames"]))
    line("CPU per drape, as built (replayed if it can)", lambda c: f"{c.get('replayed', c['stepped'])['cpu_s']:.2f} s")
    line("CPU per frame, as built", lambda c: f"{1e3 * c.get('replayed', c['stepped'])['cpu_s'] / max(c['stepped']['frames'], 1):.1f} ms")
    line("CPU per drape, stepped", lambda c: f"{c['stepped']['cpu_s']:.2f} s")
    line("Python launches per frame, as built", lambda c: f"{c.get('replayed', c['stepped'])['launches_per_frame']:.0f}")
    line("Python launches per frame, stepped", lambda c: f"{c['stepped']['launches_per_frame']:.0f}")
    print("shares of the stepped drape's CPU:")
    for k in ("pcg", "self_forces", "untangle", "broad_phase", "body", "build", "other"):
        line(f"  {LABELS[k]}", lambda c, k=k: f"{c['stepped']['shares'].get(k, 0.0):.1%}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", metavar="REV", default="4a77118", help="git revision to compare with")
    ap.add_argument("--types", nargs="+", default=["skirt"], choices=("skirt", "shirt", "kimono"))
    ap.add_argument("--i", type=int, default=0, help="the sample (seed i, body seed 1000 + i)")
    ap.add_argument("--resolutions", nargs="+", choices=("coarse", "default"), default=["coarse", "default"])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--worker", metavar="CODE", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return _worker(args.worker)

    import baseline

    jobs = [{"type": t, "i": args.i, "resolution": r} for r in args.resolutions for t in args.types]
    with contextlib.ExitStack() as stack:
        base_path, sha = baseline.enter(stack, args.baseline)
        base = _run(base_path, jobs)
        cur = _run(REPO, jobs)
    cols = []
    for job, b, c in zip(jobs, base, cur):
        name = f"{job['type']}/{job['resolution']}"
        cols += [(f"{name} {sha[:7]}", b), (f"{name} now", c)]
    if args.json:
        print(json.dumps({"jobs": jobs, "baseline": sha, "columns": cols}, indent=2))
    else:
        print_table(cols)
    return 0


if __name__ == "__main__":
    import baseline  # beside this file: the script's folder is on sys.path

    sys.exit(baseline.run_main(main))
