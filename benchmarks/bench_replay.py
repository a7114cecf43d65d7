"""Replayed solver steps against stepped ones: the cost of a drape and of a frame.

    python benchmarks/bench_replay.py [--n 1] [--types skirt shirt kimono]
                                      [--resolutions coarse default] [--frames-only] [--json]

One warm Draper drapes each sample (seeded PatternSamples on seeded bodies, as
bench_drape draws them) with ``DrapeSettings.replay`` off and on, four times
(off, on, on, off, or on, off, off, on for the next sample: interleaved, so both
see the same machine), and prints per type and resolution the median CPU seconds
(``time.process_time``) and wall seconds per drape, the CPU milliseconds per
frame (the simulation steps only: ``Replay.run`` timed, over the drape's frames,
the equilibrium check's steps included), their ratios off / on (above 1: replay
is faster), whether the two drapes are the same bit for bit, and the quality
figures (the same when they are). Replay off is the stepping loop of main.

Then, because whole drapes tens of seconds apart meet a shared machine at
different speeds, the per-frame cost once more on one continuing simulation of
each garment (placed, real material), stepped and replayed in alternate blocks
of 4 frames (``--frames-only``: just this part).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parent))

QUALITY = ("seam_gap_m", "max_penetration_m", "strain_p99", "equilibrium_mean_m", "equilibrium_p95_m")


def _step_timer():
    """Wrap Replay.run to sum its CPU seconds (the steps) into the returned dict."""
    from garment_ops.drape import replay

    acc = {"cpu_s": 0.0}
    run = replay.Replay.run

    def timed(self, work, s0, s1, *variant):
        c = time.process_time()
        out = run(self, work, s0, s1, *variant)
        acc["cpu_s"] += time.process_time() - c
        return out

    replay.Replay.run = timed
    return acc


def bench(types, resolutions, n: int) -> dict:
    import numpy as np

    from bench_drape import _scene
    from garment_ops.drape import Draper, DrapeSettings

    draper = Draper()
    compile_s = draper.warm_up()
    steps = _step_timer()
    cells = {}
    k = 0
    for res in resolutions:
        for gt in types:
            rows = {False: [], True: []}
            same = True
            for i in range(n):
                sample, body = _scene(gt, i, res)
                order = (False, True, True, False) if k % 2 == 0 else (True, False, False, True)
                k += 1
                verts = []
                for on in order:
                    steps["cpu_s"] = 0.0
                    c0, t0 = time.process_time(), time.perf_counter()
                    r = draper.drape(sample, body, settings=dataclasses.replace(DrapeSettings(), replay=on))
                    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
                    q = r.quality
                    rows[on].append({"cpu_s": cpu, "wall_s": wall, "step_cpu_s": steps["cpu_s"], "frames": r.frames,
                                     "status": r.status, "reason": r.reason, "attempts": r.attempts,
                                     **{f: getattr(q, f) for f in QUALITY}})
                    verts.append(r.verts)
                    print(f"  {res:7s} {gt:6s} #{i} replay {'on ' if on else 'off'}: {r.status:6s} {r.reason or '':14s} "
                          f"cpu {cpu:6.2f} s wall {wall:6.2f} s, {r.frames} frames, steps {1000 * steps['cpu_s'] / max(r.frames, 1):5.1f} "
                          f"ms/frame", file=sys.stderr, flush=True)
                same &= all(np.array_equal(v, verts[0]) for v in verts[1:])
            cells[f"{res}/{gt}"] = {"off": rows[False], "on": rows[True], "identical": bool(same)}
    return {"compile_seconds": compile_s, "n": n, "cells": cells}


def frame_ab(types, resolutions, blocks: int = 6, block: int = 4) -> dict:
    """CPU milliseconds per frame of one continuing simulation (the placed garment,
    real material), stepped and replayed in alternate blocks of ``block`` frames
    (``blocks`` of each): both meet the same machine within seconds."""
    from bench_drape import _scene
    from garment_ops.drape import Draper, DrapeSettings
    from garment_ops.drape.placement import place, push_outside
    from garment_ops.drape.replay import Replay
    from garment_ops.drape.settle import step_frame

    s = DrapeSettings()
    draper = Draper()
    draper.warm_up()
    dt = 1.0 / (s.fps * s.substeps)
    out = {}
    for res in resolutions:
        for gt in types:
            sample, body = _scene(gt, 0, res)
            verts, faces, cv, cf, sewn = draper._prepare(sample, body)
            x0, _ = place(sample, sewn, verts, gap=s.gap_m)
            x0 = push_outside(x0, cv, cf, s.placement_clearance_m, device=s.device)
            _, solver, pipe, contacts, state, control = draper._build(sewn, x0, cv, cf, sample.material, s)
            replay = Replay(solver)
            kernel_dot_methods = {}
            s0, s1 = state
            ms = {False: [], True: []}
            for k in range(2 * blocks + 1):
                on = k % 2 == 1  # block 0 warms up (records nothing), then off, on, off, ...
                ls = solver.linear_solver  # stepped: Newton's own native dot products, as main steps
                for name in ("step3_update_rTz", "step6_update_pTAp"):
                    if on:
                        setattr(ls, name, kernel_dot_methods[name])
                    elif name in vars(ls):
                        kernel_dot_methods[name] = vars(ls).pop(name)
                c = time.process_time()
                for _ in range(block):
                    s0, s1 = step_frame(solver, pipe, contacts, control, s0, s1, dt, s.substeps, s.collide_every_step,
                                        replay=replay if on else None)
                    s0.particle_q.numpy()
                if k:
                    ms[on].append(1000 * (time.process_time() - c) / block)
            replay.close()
            med = {on: statistics.median(v[1:] if on else v) for on, v in ms.items()}  # on: the first block records
            out[f"{res}/{gt}"] = {"off_ms": med[False], "on_ms": med[True], "x": med[False] / med[True],
                                  "blocks_off_ms": ms[False], "blocks_on_ms": ms[True]}
            print(f"  frames {res:7s} {gt:6s}: off {med[False]:6.1f} ms, on {med[True]:6.1f} ms per frame "
                  f"(blocks of {block}: off {[round(v) for v in ms[False]]}, on {[round(v) for v in ms[True]]})",
                  file=sys.stderr, flush=True)
    return out


def _med(rows, key):
    return statistics.median(r[key] for r in rows)


def summarise(payload: dict) -> dict:
    out = {}
    for name, c in payload["cells"].items():
        s = {}
        for side in ("off", "on"):
            rows = c[side]
            s[side] = {"cpu_s": _med(rows, "cpu_s"), "wall_s": _med(rows, "wall_s"),
                       "frame_ms": statistics.median(1000 * r["step_cpu_s"] / max(r["frames"], 1) for r in rows),
                       "frames": _med(rows, "frames"), "ok": sum(r["status"] == "ok" for r in rows) / len(rows),
                       **{f: _med(rows, f) for f in QUALITY}}
        s["ratio"] = {f: s["off"][f] / max(s["on"][f], 1e-12) for f in ("cpu_s", "wall_s", "frame_ms")}
        s["identical"] = c["identical"]
        out[name] = s
    return out


def print_table(summary: dict, payload: dict) -> None:
    if summary:
        _print_drapes(summary, payload)
    if payload.get("frames"):
        print("one simulation, stepped and replayed in alternate blocks of frames (CPU ms per frame, medians; "
              "the first replayed block, which records, left out):")
        for name, f in payload["frames"].items():
            print(f"  {name:16s} off {f['off_ms']:7.1f}  on {f['on_ms']:7.1f}  x {f['x']:5.2f}")


def _print_drapes(summary: dict, payload: dict) -> None:
    print(f"replay benchmark: {payload['n']} sample(s) per cell, each draped 2x replay off and 2x on, interleaved; "
          f"medians; kernel compile/load {payload['compile_seconds']:.1f} s excluded")
    print(f"{'cell':16s} {'cpu s/drape':>20s} {'wall s/drape':>20s} {'step cpu ms/frame':>22s} {'frames':>6s} "
          f"{'ok':>4s} {'same':>5s}")
    print(f"{'':16s} {'off':>6s} {'on':>6s} {'x':>6s} {'off':>6s} {'on':>6s} {'x':>6s} {'off':>7s} {'on':>7s} {'x':>6s}")
    for name, s in summary.items():
        a, b, x = s["off"], s["on"], s["ratio"]
        print(f"{name:16s} {a['cpu_s']:6.2f} {b['cpu_s']:6.2f} {x['cpu_s']:6.2f} {a['wall_s']:6.2f} {b['wall_s']:6.2f} "
              f"{x['wall_s']:6.2f} {a['frame_ms']:7.1f} {b['frame_ms']:7.1f} {x['frame_ms']:6.2f} {b['frames']:6.0f} "
              f"{b['ok']:4.0%} {'yes' if s['identical'] else 'NO':>5s}")
    print("quality (medians, replay off -> on):")
    for name, s in summary.items():
        print(f"  {name:16s} ok {s['off']['ok']:.0%} -> {s['on']['ok']:.0%}; "
              + ", ".join(f"{f} {s['off'][f]:.4g} -> {s['on'][f]:.4g}" for f in QUALITY))
    print("(x: off / on, above 1 is faster with replay; same: replayed drapes equal stepped ones bit for bit)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1, help="samples per type and resolution")
    ap.add_argument("--types", nargs="+", default=["skirt", "shirt", "kimono"])
    ap.add_argument("--resolutions", nargs="+", choices=("coarse", "default"), default=["coarse", "default"])
    ap.add_argument("--frames-only", action="store_true",
                    help="only the alternating blocks of frames of one simulation (no whole drapes)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    payload = {"compile_seconds": 0.0, "n": 0, "cells": {}} if args.frames_only else bench(args.types, args.resolutions, args.n)
    payload["frames"] = frame_ab(args.types, args.resolutions)
    summary = summarise(payload)
    if args.json:
        print(json.dumps({"summary": summary, **payload}, indent=2, default=str))
    else:
        print_table(summary, payload)
    return 0


if __name__ == "__main__":
    sys.exit(main())
