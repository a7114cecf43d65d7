"""The main job (``garment studio``) end to end on a one-type miniature: a real dataset build
with Newton on a local Ray, training on Ray Train, registration and promotion in MLflow, then
the designers' service on a loopback port; a second run simulates and trains nothing."""

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request

import pytest

pytest.importorskip("ray")
pytest.importorskip("torch")
pytest.importorskip("newton")
mlflow = pytest.importorskip("mlflow")

from conftest import REPO, ctrl_c_default, free_port, kill_group  # noqa: E402


@pytest.fixture()
def rtmp():
    d = tempfile.mkdtemp(prefix="gst", dir="/tmp")  # short: Ray's socket paths are length-limited
    yield d
    shutil.rmtree(d, ignore_errors=True)


def test_studio_builds_trains_promotes_and_serves(tmp_path, rtmp):
    store = tmp_path / "studio.zarr"
    build = tmp_path / "build.json"
    build.write_text(json.dumps({
        "name": "studio-test", "garment_types": ["skirt"], "samples_per_type": 3, "resolution": "coarse",
        "sketches_per_drape": 2, "time_budget_s": 60, "retry_gentler": False, "store": str(store),
        "progress_interval_s": 5, "workers": 2, "test_fraction": 0.0}))
    train = tmp_path / "train.json"
    train.write_text(json.dumps({
        "store": str(store), "garment_types": ["skirt"], "epochs": 12, "batch_size": 8, "patience": 0,
        "val_fraction": 0.0, "style_epochs": 5, "baseline": False, "checkpoint_every": 6,
        "model": {"s2l_width": 64, "n_pca": 10}, "storage_path": str(tmp_path / "runs"), "name": "studio-test"}))
    env = {**os.environ, "TMPDIR": rtmp, "RAY_TMPDIR": rtmp, "RAY_USAGE_STATS_ENABLED": "0",
           "MLFLOW_DISABLE_TELEMETRY": "true", "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}
    env.pop("RAY_ADDRESS", None)
    cmd = [sys.executable, "-m", "garment_ops.cli", "studio", "--config", str(build), "--train-config", str(train)]
    port = free_port()
    logf = tmp_path / "studio.log"
    proc = subprocess.Popen(cmd + ["--port", str(port)], env=env, cwd=tmp_path, stdout=open(logf, "w"),
                            stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=ctrl_c_default)
    try:
        t0 = time.monotonic()
        while "is up at" not in logf.read_text():
            assert proc.poll() is None and time.monotonic() - t0 < 900, logf.read_text()[-4000:]
            time.sleep(2)
        out = logf.read_text()
        for step in ("studio 1/4: dataset", "studio 2/4: training skirt", "studio 3/4: promoting", "studio 4/4: serving"):
            assert step in out
        assert "garment-skirt version 1 -> production" in out and f"http://127.0.0.1:{port}/" in out
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/readyz", timeout=30) as resp:
            assert json.loads(resp.read())["models"]["skirt"]["version"] == "1"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30) as resp:
            assert resp.status == 200 and "text/html" in resp.headers["Content-Type"]
        proc.send_signal(signal.SIGINT)  # Ctrl-C: a clean stop, even after Ray Train ran in this process
        assert proc.wait(120) == 0, logf.read_text()[-3000:]
        assert "stopping" in logf.read_text() and "Traceback" not in logf.read_text()
    finally:
        kill_group(proc)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"  # beside the store
    client = mlflow.tracking.MlflowClient(uri, registry_uri=uri)
    mv = client.get_model_version_by_alias("garment-skirt", "production")
    assert str(mv.version) == "1" and "garment studio" in mv.tags.get("production_reason", "")

    # again: nothing is simulated or trained twice
    r = subprocess.run(cmd + ["--no-serve"], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    assert "build finished: 0 ok, 0 failed this run" in r.stdout and "production models exist" in r.stdout, r.stdout
    assert len(client.search_model_versions("name='garment-skirt'")) == 1
