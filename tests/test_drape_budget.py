"""Drape budgets: running out of budget in any phase is ``timeout`` (never a
quality reason of an unfinished state), and the budget counts the simulating
process's CPU time, so a competing process does not change how a drape ends."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("newton")
pytest.importorskip("warp")

from garment_ops.body import make_body, measure  # noqa: E402
from garment_ops.drape import Draper, DrapeSettings  # noqa: E402
from garment_ops.patterns import make_sample  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def scene():
    body = make_body(None)
    sample = make_sample("skirt", measurements=measure(body), resolution="coarse")
    return Draper(), sample, body


@pytest.mark.parametrize("budget_s", [0.02, 0.4, 1.2])
def test_out_of_budget_in_any_phase_is_timeout(scene, budget_s):
    """Budgets that stop the drape after its first frame, in the soft phase and
    later all end 'timeout', with the frames it got."""
    draper, sample, body = scene
    s = dataclasses.replace(DrapeSettings(), budget_s=budget_s)
    r = draper.drape(sample, body, settings=s, retry=False)
    assert r.status == "failed" and r.reason == "timeout", (r.reason, r.frames)
    assert 1 <= r.frames < s.sew_max_frames + s.drape_frames + s.max_frames
    assert r.verts is not None  # the unfinished state is kept for inspection, marked timeout
    # the result carries the CPU seconds the budget counted: the attempt ran past its budget in
    # CPU time (the wall-clock stop is 4x the budget + 30 s, far away); CPU may exceed wall
    # seconds when several threads run, so nothing is asserted between the two
    assert math.isfinite(r.cpu_seconds) and r.cpu_seconds > 0.0
    assert r.history[0]["cpu_seconds"] > budget_s, r.history
    assert r.report()["cpu_seconds"] == r.cpu_seconds


def test_a_drape_with_budget_to_spare_is_not_timeout(scene):
    """The same drape with enough budget ends by settling (the classification above is the budget's)."""
    draper, sample, body = scene
    r = draper.drape(sample, body, settings=dataclasses.replace(DrapeSettings(), budget_s=600.0), retry=False)
    assert r.reason != "timeout"
    assert math.isfinite(r.cpu_seconds) and 0.0 < r.history[0]["cpu_seconds"] <= 600.0


_CHILD = r"""
import dataclasses, json, os, sys, time
os.sched_setaffinity(0, {int(sys.argv[2])})
from garment_ops.body import make_body, measure
from garment_ops.drape import Draper, DrapeSettings
from garment_ops.patterns import make_sample
body = make_body(None)
sample = make_sample("skirt", measurements=measure(body), resolution=sys.argv[3])
d = Draper(); d.warm_up()
print("ready", flush=True)
sys.stdin.readline()  # the parent says go once its busy loops (if any) are running
w0, c0 = time.perf_counter(), time.process_time()
r = d.drape(sample, body, settings=dataclasses.replace(DrapeSettings(), budget_s=float(sys.argv[1])), retry=False)
print(json.dumps({"reason": r.reason, "frames": r.frames,
                  "cpu_share": (time.process_time() - c0) / (time.perf_counter() - w0)}))
"""


BUSY_RESOLUTION = "default"
"""The busy-loop test's skirt: at default resolution a replayed drape still takes ~4-6 s of CPU,
so a short budget ends it well before it could settle (a coarse one now finishes in ~1.6 s)."""


def _drape_child(budget: float, core: int, busy_loops: int = 0) -> dict:
    """One drape in a child pinned to ``core``; ``busy_loops`` busy loops are started on that
    core once the child has imported and warmed up, so they compete with the drape itself
    (placement, model build and frames: what the budget counts) but not with its imports and
    kernel loading, which at a quarter of a core took most of this test's minutes. Returns
    the child's JSON line."""
    import tempfile

    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    with tempfile.TemporaryFile("w+") as err:
        child = subprocess.Popen([sys.executable, "-c", _CHILD, str(budget), str(core), BUSY_RESOLUTION],
                                 stdin=subprocess.PIPE,
                                 stdout=subprocess.PIPE, stderr=err, text=True, env=env, cwd=REPO)
        busy = []
        try:
            for line in child.stdout:  # warp may print its banner first
                if line.strip() == "ready":
                    break
            busy = [subprocess.Popen([sys.executable, "-c",
                                      f"import os\nos.sched_setaffinity(0, {{{core}}})\nwhile True: pass"],
                                     start_new_session=True) for _ in range(busy_loops)]
            if busy:
                time.sleep(0.5)  # they are spinning on the core before the drape starts
            out, _ = child.communicate("go\n", timeout=300)
        finally:
            for b in busy:
                b.kill()
                b.wait(10)
            if child.poll() is None:
                child.kill()
                child.wait(10)
        err.seek(0)
        assert child.returncode == 0, err.read()[-2000:]
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs CPU affinity")
def test_a_tight_budget_ends_the_same_way_under_competing_busy_loops():
    """Three busy loops on the drape's core leave it about a quarter of the core:
    a wall-clock budget would then end the drape after about a quarter of the
    frames. Counted in CPU time it ends the same way (timeout) after about as
    many frames as alone (CPU time per frame varies by +-25 % between runs on a
    shared machine, and more under time-slicing, hence the margin). The budget is
    large enough that the frames, not the set-up before them (placement, model
    build), take most of it: before issue 20's collision work (three model builds
    of 1.5-2 s of CPU in all) a 2 s budget got 1-6 frames and 6 s 30-41; with one
    build and gated untangling a 6 s coarse skirt finishes (155 frames) and 2 s
    gets 82 frames alone, 66 beside the busy loops; with replayed steps
    (garment_ops/drape/replay.py) a whole coarse drape takes ~1.6-2.6 s, too near any
    budget that leaves room for frames (the suite saw it fail beside other work), so the
    skirt is at default resolution (BUSY_RESOLUTION): 1.5 s got 24 frames alone and 30
    beside the loops, of a drape of ~4-6 s."""
    core = sorted(os.sched_getaffinity(0))[-1]
    budget = 1.5
    quiet = _drape_child(budget, core)
    loaded = _drape_child(budget, core, busy_loops=3)
    assert loaded["cpu_share"] < 0.5, loaded  # the busy loops really took most of the core
    assert quiet["reason"] == loaded["reason"] == "timeout", (quiet, loaded)
    # a wall-clock budget gives about cpu_share x the frames (1 vs 31 measured); CPU time per frame
    # itself grows when the core is time-sliced with busy loops and the other core is busy too
    # (17 vs 31 seen in a fresh-clone run beside other work), hence the margin
    assert loaded["frames"] >= 0.3 * quiet["frames"], (quiet, loaded)
