"""Recorded and replayed solver steps (garment_ops/drape/replay.py) give the drape
that stepping gives, bit for bit: a real coarse garment through every default
phase (soft fall with held supports, settle, equilibrium check) with gated
edge-face untangling on (a shirt) and off (a skirt), and sewing springs whose rest
lengths change every frame in a persistent buffer. A spy on
Replay.run counts what was recorded and replayed, so a replay that silently fell
back to stepping fails the test instead of passing it."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("newton")
pytest.importorskip("warp")

from garment_ops.body import make_body, measure, sample_betas  # noqa: E402
from garment_ops.drape import Draper, DrapeSettings  # noqa: E402
from garment_ops.drape import replay as replay_mod  # noqa: E402
from garment_ops.drape import sewing  # noqa: E402
from garment_ops.drape.draper import _tiny_scene  # noqa: E402
from garment_ops.patterns import random_sample  # noqa: E402


@pytest.fixture(scope="module")
def draper():
    d = Draper()
    d.warm_up()
    return d


@pytest.fixture
def counts(monkeypatch):
    """Replay.run calls, by what they did: recorded, replayed, or stepped plainly."""
    seen = {"recorded": 0, "replayed": 0, "stepped": 0, "variants": set()}
    run = replay_mod.Replay.run

    def counting(self, work, s0, s1, *variant):
        r0, p0 = self.recorded, self.replayed
        out = run(self, work, s0, s1, *variant)
        if self.recorded > r0:
            seen["variants"].add(variant)
        seen["recorded"] += self.recorded - r0
        seen["replayed"] += self.replayed - p0
        seen["stepped"] += not self.active
        return out

    monkeypatch.setattr(replay_mod.Replay, "run", counting)
    return seen


def _same_quality(a, b) -> None:
    qa, qb = dataclasses.asdict(a.quality), dataclasses.asdict(b.quality)
    assert qa.keys() == qb.keys()
    for k in qa:
        va, vb = qa[k], qb[k]
        if isinstance(va, float) and math.isnan(va):
            assert isinstance(vb, float) and math.isnan(vb), k
        else:
            assert va == vb, (k, va, vb)


def _both(draper, sample, body, settings, counts):
    """The drape stepped, then replayed; the counts of each."""
    out = []
    for on in (False, True):
        counts.update(recorded=0, replayed=0, stepped=0, variants=set())
        r = draper.drape(sample, body, settings=dataclasses.replace(settings, replay=on), retry=False)
        out.append((r, dict(counts)))
    return out


@pytest.mark.parametrize("garment_type, untangling", [("shirt", {True, False}), ("skirt", {False})],
                         ids=["shirt-switching", "skirt-off"])
def test_replayed_drape_equals_stepped(draper, counts, garment_type, untangling):
    """Coarse seed-0 drapes: the shirt's welded model starts tangled, so its tangle test turns
    edge-face untangling on at its first frame and off again after clean tests; the skirt never
    tangles, so it runs without. Steps of both settings are recorded and replayed."""
    body = make_body(sample_betas(np.random.default_rng(1000)))
    sample = random_sample(garment_type, seed=0, measurements=measure(body), resolution="coarse")
    (a, ca), (b, cb) = _both(draper, sample, body, DrapeSettings(), counts)
    assert ca["recorded"] == ca["replayed"] == 0 and ca["stepped"] > 0
    # up to 4 recordings a phase and untangling setting with 5 substeps, 3 in the check (20 substeps)
    assert cb["stepped"] == 0 and 0 < cb["recorded"] <= 24 and cb["replayed"] > 20 * cb["recorded"]
    assert {v[1] for v in cb["variants"]} == untangling, cb["variants"]  # untangling on / off
    assert a.status == b.status == "ok", (a.reason, b.reason)
    assert a.reason == b.reason and a.frames == b.frames > 20
    assert np.array_equal(a.verts, b.verts) and np.array_equal(a.raw_verts, b.raw_verts)
    _same_quality(a, b)
    assert len(b.quality.equilibrium_trace) == DrapeSettings().equilibrium_frames


def test_replayed_sewing_springs_equal_stepped(draper, counts, monkeypatch):
    """Every plain seam sewn by springs (the layout gap threshold below zero): the sew phase's
    rest lengths shrink every frame in place, the recorded steps read them."""
    monkeypatch.setattr(sewing, "SPRING_SEAM_GAP_M", -1.0)
    sample, body = _tiny_scene()
    assert len(sewing.sew(sample).spring_pairs) == 3
    s = DrapeSettings(min_frames=2, max_frames=6, drape_frames=4, equilibrium_frames=1)
    (a, ca), (b, cb) = _both(draper, sample, body, s, counts)
    assert cb["replayed"] > 3 * cb["recorded"] > 0 and ca["replayed"] == 0
    assert a.frames == b.frames and a.status == b.status and a.reason == b.reason
    # the sew phase ran its frames and the springs pulled the 20 cm placed gap under 1 cm (then welded)
    assert b.frames > s.sew_max_frames and b.quality.seam_gap_m < 0.01
    assert np.array_equal(a.verts, b.verts) and np.array_equal(a.raw_verts, b.raw_verts)
    _same_quality(a, b)


def test_replay_falls_back_to_stepping():
    """Where recording is not possible the steps run plainly, and the reason says why."""
    calls = []

    def work(s0, s1, first):
        calls.append(first)
        return s1, s0

    off = replay_mod.Replay(SimpleNamespace(device="cpu"), enabled=False)
    assert not off.active and "off" in off.reason
    no_pcg = replay_mod.Replay(SimpleNamespace(device="cpu"))  # no Style3D linear solver
    assert not no_pcg.active and "PCG" in no_pcg.reason
    assert no_pcg.run(work, "a", "b", True) == ("b", "a") and calls == [True]
    assert no_pcg.recorded == no_pcg.replayed == 0
    assert replay_mod.capture_supported("cpu")
