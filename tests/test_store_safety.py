"""Two drivers on one store, and damaged stores.

- the lease: a second holder is refused naming the first; a SIGKILLed holder's
  lease expires (at once when it ran on this host); two real builds started together: one runs, the other is
  refused in one line, and no sample is simulated twice;
- every kind of damage (corrupt, truncated and deleted chunks, a corrupt status,
  a missing array or group) is reported by ``verify`` with its sample and
  array, and ``verify --repair`` marks exactly those samples pending;
- a build on a repaired store simulates the repaired samples again and nothing else.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from garment_ops.dataset import lease as L
from garment_ops.dataset import store as S
from garment_ops.dataset.info import summary
from garment_ops.dataset.verify import verify

from test_bad_inputs import _fake_store, run_cli

REPO = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------- the lease

_HOLDER = r"""
import socket, sys, time
if len(sys.argv) > 2:  # a holder on another host: its pid means nothing here
    socket.gethostname = lambda: sys.argv[2]
from garment_ops.dataset import lease as L
lease = L.acquire(sys.argv[1], "holder A")
print("held", flush=True)
while True:
    lease.renew()
    time.sleep(0.2)
"""


def _holder(url: str, *host: str) -> subprocess.Popen:
    a = subprocess.Popen([sys.executable, "-c", _HOLDER, url, *host], stdout=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONPATH": str(REPO)}, start_new_session=True)
    assert a.stdout.readline().strip() == "held"
    return a


def test_a_second_holder_is_refused_and_a_killed_holders_lease_expires(tmp_path, monkeypatch):
    """A holder on another host (its pid cannot be checked from here) keeps the lease until
    its heartbeat is older than the TTL."""
    monkeypatch.setenv("GARMENT_LEASE_TTL_S", "3")
    url = str(tmp_path / "s.zarr")
    a = _holder(url, "another-host")
    try:
        with pytest.raises(L.LeaseHeld, match=f"holder A \\(pid {a.pid} on another-host"):
            L.acquire(url, "B", settle_s=0.1)
        time.sleep(4.0)  # longer than the TTL: a live holder keeps its lease by renewing it
        with pytest.raises(L.LeaseHeld, match=f"pid {a.pid}"):
            L.acquire(url, "B", settle_s=0.1)
        assert L.holder_of(url)["pid"] == a.pid
    finally:
        os.killpg(a.pid, signal.SIGKILL)
        a.wait(10)
    with pytest.raises(L.LeaseHeld):  # killed just now: its heartbeat is fresh
        L.acquire(url, "B", settle_s=0.1)
    time.sleep(3.5)
    lease = L.acquire(url, "B", settle_s=0.1)  # expired: taken over
    assert L.holder_of(url)["what"] == "B"
    lease.release()
    assert L.holder_of(url) is None and not Path(url + ".lease").exists()


@pytest.mark.parametrize("reaped", [True, False], ids=["reaped", "zombie"])
def test_a_killed_holder_on_this_host_frees_the_lease_at_once(tmp_path, reaped):
    """``ray job stop`` SIGKILLs a driver that takes more than 3 s to shut down; the job
    submitted again on the same node must not wait out the TTL (60 s) for a dead process."""
    url = str(tmp_path / "s.zarr")
    a = _holder(url)
    try:
        with pytest.raises(L.LeaseHeld, match=f"pid {a.pid}"):  # alive: refused
            L.acquire(url, "B", settle_s=0.1)
    finally:
        os.killpg(a.pid, signal.SIGKILL)
    if reaped:
        a.wait(10)
    else:  # killed, not yet reaped by its parent
        deadline = time.monotonic() + 10
        while Path(f"/proc/{a.pid}/stat").read_bytes().rsplit(b")", 1)[-1].split()[0] != b"Z":
            assert time.monotonic() < deadline
            time.sleep(0.05)
    try:
        lease = L.acquire(url, "B", settle_s=0.1)
        assert L.holder_of(url)["what"] == "B"
        lease.release()
    finally:
        a.wait(10)


def test_a_holder_that_lost_its_lease_learns_it(tmp_path, monkeypatch):
    monkeypatch.setenv("GARMENT_LEASE_TTL_S", "1")
    url = str(tmp_path / "s.zarr")
    first = L.acquire(url, "first", settle_s=0.05)
    time.sleep(1.5)  # it stalled past the TTL
    second = L.acquire(url, "second", settle_s=0.05)
    with pytest.raises(L.LeaseHeld, match="lost the lease"):
        first.renew(force=True)
    second.renew(force=True)
    second.release()


def test_the_lease_works_on_an_object_store_through_fsspec(monkeypatch):
    """fsspec's in-memory file system stands in for S3/GCS (no local paths, no O_EXCL)."""
    monkeypatch.setenv("GARMENT_LEASE_TTL_S", "1.5")
    url = f"memory://bucket/{os.getpid()}-{time.time_ns()}.zarr"
    first = L.acquire(url, "first", settle_s=0.05)
    for _ in range(4):  # renewed: kept past the TTL
        time.sleep(0.5)
        first.renew(force=True)
    with pytest.raises(L.LeaseHeld, match="in use by first"):
        L.acquire(url, "second", settle_s=0.05)
    time.sleep(2.0)  # not renewed (as if killed): expired
    second = L.acquire(url, "second", settle_s=0.05)
    assert L.holder_of(url)["what"] == "second"
    second.release()


# ---------------------------------------------------------------- damage, verify, repair


def _damage(store: Path, kind: str) -> dict:
    """Damage the fake store in one way; returns {index: array} that verify must name."""
    g = store / "skirt"
    if kind == "corrupt chunk":
        (g / "verts/c/1/0/0").write_bytes(os.urandom(64))
        return {1: "verts"}
    if kind == "truncated chunk":
        p = g / "sketches/c/2/0/0/0"
        p.write_bytes(p.read_bytes()[:9])
        return {2: "sketches"}
    if kind == "deleted chunk":
        (g / "uv/c/3/0/0").unlink()
        return {3: "uv"}
    if kind == "deleted sketch":
        (g / "sketches/c/0/0/0/0").unlink()
        return {0: "sketches"}
    if kind == "corrupt status":
        (g / "status/c/0").write_bytes(b"\xff\x00\xff")
        return {0: "status"}
    if kind == "bad status code":
        import zarr

        zarr.open_group(str(store), mode="r+")["skirt"]["status"][2] = 7
        return {2: "status"}
    if kind == "corrupt split":
        (g / "split/c/0").write_bytes(b"nonsense")
        return {i: "split" for i in range(6)}
    if kind == "missing array":
        shutil.rmtree(g / "stats")
        return {i: "stats" for i in range(6)}
    raise AssertionError(kind)


DAMAGE = ["corrupt chunk", "truncated chunk", "deleted chunk", "deleted sketch", "corrupt status", "bad status code",
          "corrupt split", "missing array"]


@pytest.mark.parametrize("kind", DAMAGE)
def test_verify_names_each_damage_and_repair_marks_exactly_those_pending(tmp_path, kind):
    store = tmp_path / "ds.zarr"
    _fake_store(store)  # samples 0-3 ok, 4-5 pending
    url = str(store)
    assert verify(url).clean
    before = S.open_root(url)["skirt"]["finished_at"][:]
    expect = _damage(store, kind)
    r = verify(url)
    assert not r.clean
    found = r.types["skirt"].damaged
    assert set(found) == set(expect), (found, expect)
    assert all(expect[i] in found[i] for i in expect), found
    code, out, err, _, _ = run_cli(["dataset", "verify", url], str(tmp_path))
    assert code == 1 and f"damaged sample" in out and "Traceback" not in err, (out, err)
    code, out, err, _, _ = run_cli(["dataset", "verify", url, "--repair", "--json"], str(tmp_path))
    assert code == 0, err
    assert json.loads(out)["damaged_samples"] == len(expect)
    assert verify(url).clean
    grp = S.open_root(url)["skirt"]
    status = grp["status"][:]
    for i in range(6):
        if i in expect and (kind not in ("corrupt split", "missing array") or i < 4):
            assert status[i] == S.PENDING, (i, status)
    untouched = [i for i in range(4) if i not in expect]
    assert (status[untouched] == S.OK).all()
    assert np.array_equal(grp["finished_at"][:][untouched], before[untouched])
    assert (grp["split"][:] <= 1).all()
    code, out, err, _, _ = run_cli(["dataset", "info", url, "--json"], str(tmp_path))
    assert code == 0 and json.loads(out)["totals"]["unreadable"] == 0, err


def test_verify_repair_recreates_a_missing_group(tmp_path):
    store = tmp_path / "ds.zarr"
    _fake_store(store)
    shutil.rmtree(store / "skirt")
    r = verify(str(store))
    assert r.problems == ["the skirt group is missing"]
    verify(str(store), repair=True)
    s = summary(str(store))
    assert s["types"]["skirt"]["pending"] == 6 and not s["problems"]


def test_a_second_driver_may_not_repair_under_a_running_build(tmp_path):
    store = tmp_path / "ds.zarr"
    _fake_store(store)
    lease = L.acquire(str(store), "garment dataset build 'x'", settle_s=0.05)
    try:
        code, out, err, _, _ = run_cli(["dataset", "verify", str(store), "--repair"], str(tmp_path))
        assert code == 2 and len(err.strip().splitlines()) == 1 and f"pid {os.getpid()}" in err, err
        code, out, err, _, _ = run_cli(["dataset", "info", str(store)], str(tmp_path))
        assert code == 0 and "in use by: garment dataset build 'x'" in out, out
    finally:
        lease.release()


# ---------------------------------------------------------------- real builds (Ray)


def _build_config(path: Path, store: Path) -> Path:
    path.write_text(json.dumps({
        "name": "pair", "garment_types": ["skirt"], "samples_per_type": 3, "resolution": "coarse",
        "sketches_per_drape": 1, "time_budget_s": 60, "retry_gentler": False,
        "drape": {"substeps": 4, "min_frames": 8, "max_frames": 20}, "workers": 1, "store": str(store),
        "mlflow_uri": "off", "progress_interval_s": 2,
    }))
    return path


def _start_build(cfg: Path, cwd: Path, tmp: str):
    env = {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": tmp, "RAY_TMPDIR": tmp, "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_ADDRESS", None)
    return subprocess.Popen([sys.executable, "-m", "garment_ops.cli", "dataset", "build", "--config", str(cfg)],
                            cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _finish(p, timeout=400):
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        pytest.fail(f"build did not finish in {timeout} s: {err[-2000:]}")
    return p.returncode, out, err


@pytest.fixture(scope="module")
def ray_tmp():
    tmp = tempfile.mkdtemp(prefix="gsafe", dir="/tmp")
    yield tmp
    shutil.rmtree(tmp, ignore_errors=True)


def test_two_builds_started_together_one_runs_the_other_is_refused_then_repair_rebuilds_only_damage(tmp_path, ray_tmp):
    pytest.importorskip("ray")
    pytest.importorskip("newton")
    store = tmp_path / "pair.zarr"
    cfg = _build_config(tmp_path / "pair.json", store)
    a, b = _start_build(cfg, tmp_path, ray_tmp), _start_build(cfg, tmp_path, ray_tmp)
    (ca, oa, ea), (cb, ob, eb) = _finish(a), _finish(b)
    assert sorted([ca, cb]) == [0, 2], (ca, ea[-2000:], cb, eb[-2000:])
    winner, loser_err = (a, eb) if ca == 0 else (b, ea)
    lines = [ln for ln in loser_err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in loser_err, loser_err[-2000:]
    assert "in use by garment dataset build 'pair'" in lines[0] and f"pid {winner.pid}" in lines[0], lines[0]
    grp = S.open_root(str(store))["skirt"]
    assert (grp["status"][:] != S.PENDING).all()
    assert (grp["sim_count"][:] == 1).all(), grp["sim_count"][:]
    assert not Path(str(store) + ".lease").exists()  # released at the end

    # damage sample 1, repair, build again: only sample 1 is simulated again
    stamp = grp["finished_at"][:]
    (store / "skirt/verts/c/1/0/0").write_bytes(os.urandom(50))
    code, out, err, _, _ = run_cli(["dataset", "verify", str(store), "--repair"], str(tmp_path))
    assert code == 0 and "skirt #1: verts" in out, (out, err)
    code, out, err = _finish(_start_build(cfg, tmp_path, ray_tmp))
    assert code == 0, err[-2000:]
    grp = S.open_root(str(store))["skirt"]
    assert grp["sim_count"][:].tolist() == [1, 2, 1]
    assert grp["finished_at"][0] == stamp[0] and grp["finished_at"][2] == stamp[2]
    assert verify(str(store)).clean


def test_a_store_on_a_read_only_file_system_says_not_writable(tmp_path):
    """A read-only bind mount (needs mount privileges; chmod does not stop root)."""
    store = tmp_path / "ro.zarr"
    _fake_store(store)
    (store / "skirt/verts/c/1/0/0").write_bytes(os.urandom(40))  # damage for --repair to write
    if subprocess.run(["mount", "--bind", str(store), str(store)], capture_output=True).returncode != 0:
        pytest.skip("cannot bind-mount here")
    try:
        if subprocess.run(["mount", "-o", "remount,ro,bind", str(store)], capture_output=True).returncode != 0:
            pytest.skip("cannot remount read-only here")
        cfg = tmp_path / "ro.json"
        cfg.write_text(json.dumps({"garment_types": ["skirt"], "samples_per_type": 8, "resolution": "coarse",
                                   "sketches_per_drape": 2, "sketch_size": 64, "store": str(store),
                                   "mlflow_uri": "off"}))
        for args in (["dataset", "build", "--config", str(cfg)], ["dataset", "verify", str(store), "--repair"]):
            code, out, err, _, _ = run_cli(args, str(tmp_path))
            lines = [ln for ln in err.splitlines() if ln.strip()]
            assert code == 2 and len(lines) == 1 and "Traceback" not in err, err[-2000:]
            assert "is not writable" in lines[0] and ".partial" not in lines[0], lines[0]
    finally:
        subprocess.run(["umount", str(store)], capture_output=True)
