"""``ray job submit`` of the build entrypoint against a head node started here
with ``ray start --head`` on loopback (its own temp dir and free ports)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray")
pytest.importorskip("zarr")
pytest.importorskip("newton")

from garment_ops.dataset import store as S  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def head():
    """A blocking ``ray start --head`` in its own process group; killed (only it) at the end."""
    tmp = tempfile.mkdtemp(prefix="ghead", dir="/tmp")
    gcs, dash = _free_port(), _free_port()
    env = {**os.environ, "TMPDIR": tmp, "RAY_TMPDIR": tmp, "RAY_USAGE_STATS_ENABLED": "0",
           "RAY_AUTH_MODE": "disabled", "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    env.pop("RAY_ADDRESS", None)
    proc = subprocess.Popen(
        [str(BIN / "ray"), "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={gcs}",
         "--dashboard-host=127.0.0.1", f"--dashboard-port={dash}", "--num-cpus=2", f"--temp-dir={tmp}/ray",
         "--disable-usage-stats", "--include-dashboard=true"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    url = f"http://127.0.0.1:{dash}"
    t0 = time.monotonic()
    while True:
        try:
            with urllib.request.urlopen(f"{url}/api/version", timeout=2) as r:
                if r.status == 200:
                    break
        except OSError:
            pass
        if proc.poll() is not None or time.monotonic() - t0 > 120:
            proc.kill()
            pytest.fail("ray start --head did not come up")
        time.sleep(1.0)
    yield url, env
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(30)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    shutil.rmtree(tmp, ignore_errors=True)


def test_ray_job_submit_runs_the_build(head, tmp_path):
    url, env = head
    cfg = tmp_path / "job.json"
    cfg.write_text(json.dumps({
        "garment_types": ["skirt"], "samples_per_type": 2, "resolution": "coarse", "sketches_per_drape": 1,
        "time_budget_s": 10, "retry_gentler": False, "drape": {"substeps": 4, "min_frames": 8, "max_frames": 20},
        "progress_interval_s": 2, "store": "relative.zarr",
    }))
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
