"""``ray job submit`` of the build entrypoint against a head node started here
with ``ray start --head`` on loopback (its own temp dir and free ports)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray")
pytest.importorskip("zarr")
pytest.importorskip("newton")

from garment_ops.dataset import store as S  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
# the ``head`` fixture (ray start --head on loopback) lives in conftest.py


def _job_config(tmp_path: Path, samples: int, **extra) -> Path:
    """A cheap skirt-only build config for jobs, written as JSON."""
    cfg = tmp_path / "job.json"
    cfg.write_text(json.dumps({
        "garment_types": ["skirt"], "samples_per_type": samples, "resolution": "coarse", "sketches_per_drape": 1,
        "time_budget_s": 10, "retry_gentler": False, "drape": {"substeps": 4, "min_frames": 8, "max_frames": 20},
        "progress_interval_s": 2, **extra,
    }))
    return cfg


def test_ray_job_submit_runs_the_build(head, tmp_path):
    url, env = head
    cfg = _job_config(tmp_path, 2, store="relative.zarr")
    store = tmp_path / "job.zarr"
    r = subprocess.run(
        [str(BIN / "ray"), "job", "submit", "--address", url, "--working-dir", str(REPO), "--",
         "python", "-m", "workflows.build_dataset", "--config", str(cfg), "--store", str(store),
         "--mlflow-uri", f"sqlite:///{tmp_path / 'mlflow.db'}"],
        env=env, cwd=REPO, capture_output=True, text=True, timeout=400,
    )
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert "succeeded" in out and "build finished" in out
    assert "samples/min" in out  # progress lines in the job log
    root = S.open_root(str(store))
    status = root["skirt"]["status"][:]
    assert len(status) == 2 and (status != S.PENDING).all()
    reasons = root["skirt"]["reason"][:]
    assert all((s == S.OK) == (reasons[i] == 0) for i, s in enumerate(status))
    assert np.isfinite(root["skirt"]["finished_at"][:]).all()
    assert (tmp_path / "mlflow.db").exists()


def _consistent(store: Path) -> np.ndarray:
    grp = S.open_root(str(store))["skirt"]
    status = grp["status"][:]
    for i in np.flatnonzero(status != S.PENDING):
        assert np.isfinite(grp["finished_at"][i])
        if status[i] == S.OK:
            assert np.isfinite(grp["verts"][i]).all()
        else:
            assert grp["reason"][i] != 0
    return status


def test_ray_job_stop_leaves_a_consistent_store_and_resubmit_continues(head, tmp_path):
    url, env = head
    cfg = _job_config(tmp_path, 16, mlflow_uri="off")
    store = tmp_path / "stop.zarr"
    ray_bin = str(BIN / "ray")

    def submit(sid: str, wait: bool) -> subprocess.CompletedProcess:
        return subprocess.run(
            [ray_bin, "job", "submit", "--address", url, "--submission-id", sid, "--working-dir", str(REPO)]
            + ([] if wait else ["--no-wait"])
            + ["--", "python", "-m", "workflows.build_dataset", "--config", str(cfg), "--store", str(store)],
            env=env, cwd=REPO, capture_output=True, text=True, timeout=400)

    r = submit("garment-stop-1", wait=False)
    assert r.returncode == 0, r.stdout + r.stderr
    t0 = time.monotonic()
    while True:
        try:
            if (S.open_root(str(store))["skirt"]["status"][:] != S.PENDING).sum() >= 2:
                break
        except Exception:  # noqa: BLE001 - not created yet
            pass
        assert time.monotonic() - t0 < 240, "the job made no progress"
        time.sleep(0.5)
    r = subprocess.run([ray_bin, "job", "stop", "--address", url, "garment-stop-1"], env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    st = subprocess.run([ray_bin, "job", "status", "--address", url, "garment-stop-1"], env=env,
                        capture_output=True, text=True, timeout=60)
    assert "stopped" in (st.stdout + st.stderr).lower()
    logs = subprocess.run([ray_bin, "job", "logs", "--address", url, "garment-stop-1"], env=env,
                          capture_output=True, text=True, timeout=60).stdout
    assert "interrupted" in logs, logs[-2000:]  # SIGTERM took the graceful path
    time.sleep(2.0)  # its cancelled tasks are gone
    status = _consistent(store)
    done = np.flatnonzero(status != S.PENDING)
    assert 2 <= len(done) < 16
    stamp = S.open_root(str(store))["skirt"]["finished_at"][:]

    r = submit("garment-stop-2", wait=True)  # the same job again continues the store
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    status = _consistent(store)
    assert (status != S.PENDING).all()
    grp = S.open_root(str(store))["skirt"]
    assert np.array_equal(grp["finished_at"][:][done], stamp[done])
    assert (grp["sim_count"][:][done] == 1).all()


def test_garment_dataset_build_starts_its_own_ray(tmp_path):
    """The main job's path: no address anywhere, so the build starts (and stops) a local Ray."""
    cfg = tmp_path / "one.json"
    cfg.write_text(json.dumps({
        "garment_types": ["kimono"], "samples_per_type": 1, "resolution": "coarse", "sketches_per_drape": 2,
        "time_budget_s": 10, "retry_gentler": False, "drape": {"substeps": 4, "min_frames": 8, "max_frames": 20},
        "workers": 1, "store": str(tmp_path / "one.zarr"),
    }))
    tmp = tempfile.mkdtemp(prefix="gemb", dir="/tmp")
    env = {**os.environ, "TMPDIR": tmp, "RAY_TMPDIR": tmp, "RAY_USAGE_STATS_ENABLED": "0",
           "MLFLOW_DISABLE_TELEMETRY": "true"}
    env.pop("RAY_ADDRESS", None)
    try:
        r = subprocess.run([sys.executable, "-m", "garment_ops.cli", "dataset", "build", "--config", str(cfg)],
                           env={**env, "PYTHONPATH": str(REPO)}, cwd=tmp_path,
                           capture_output=True, text=True, timeout=300)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    assert "build finished" in r.stdout and "mlflow ui --backend-store-uri sqlite:///" in r.stdout
    assert (tmp_path / "mlflow.db").exists(), "the default tracking store sits next to a local store"
    status = S.open_root(str(tmp_path / "one.zarr"))["kimono"]["status"][:]
    assert (status != S.PENDING).all()
