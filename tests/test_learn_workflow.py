"""Training on Ray Train with MLflow, as users run it: ``garment train`` (embedded Ray),
resume after a killed run, ``garment evaluate`` from the registry, retraining that promotes
only a better model, ``ray job submit`` against a loopback head, and one-line errors."""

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
pytest.importorskip("torch")
mlflow = pytest.importorskip("mlflow")

from conftest import BIN, REPO, kill_group  # noqa: E402

SMALL_MODEL = {"s2l_width": 128, "n_pca": 30}


def env_for(tmp: str) -> dict:
    env = {**os.environ, "TMPDIR": tmp, "RAY_TMPDIR": tmp, "RAY_USAGE_STATS_ENABLED": "0",
           "MLFLOW_DISABLE_TELEMETRY": "true", "PYTHONPATH": str(REPO)}
    env.pop("RAY_ADDRESS", None)
    return env


@pytest.fixture()
def rtmp():
    d = tempfile.mkdtemp(prefix="gtr", dir="/tmp")  # short: Ray's socket paths are length-limited
    yield d
    shutil.rmtree(d, ignore_errors=True)


def write_config(path: Path, store: str, root: Path, **kw) -> Path:
    cfg = {"store": store, "garment_types": ["skirt"], "epochs": 4, "batch_size": 16, "style_epochs": 5,
           "patience": 0, "model": SMALL_MODEL, "mlflow_uri": f"sqlite:///{root / 'mlflow.db'}",
           "storage_path": str(root / "runs"), "name": "t"}
    cfg.update(kw)
    path.write_text(json.dumps(cfg))
    return path


def run(args: list[str], tmp: str, timeout: int = 400, module: str = "garment_ops.cli") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module] + args, env=env_for(tmp), cwd=tmp, capture_output=True,
                          text=True, timeout=timeout)


def test_garment_train_logs_registers_and_the_model_comes_back_the_same(learn_store, tmp_path, rtmp):
    cfg = write_config(tmp_path / "t.json", learn_store, tmp_path)
    r = run(["train", "--config", str(cfg), "--json"], rtmp)
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    rep = json.loads(r.stdout)  # --json: stdout is the JSON alone
    t = rep["types"]["skirt"]
    assert t["epochs_run"] == 4 and t["registered"] == {"name": "garment-skirt", "version": "1"}
    console = r.stdout + r.stderr
    assert console.count("epoch 4/4") == 1  # progress lines with losses and ETA, each once
    assert "ETA" in console
    # Ray Train's per-checkpoint lines stay in its session logs without --verbose
    assert "Checkpoint successfully created" not in console and "Reporting training result" not in console
    ev = t["evaluation"]
    assert ev["n"] > 0 and set(ev["sketch"]) >= {"mesh_vert_pct", "garment_params_pct", "body_betas_pct"}
    # the type classifier, on every type of the store (not only the trained one), beside the model
    tc = rep["type_classifier"]
    assert tc["classes"] == ["kimono", "skirt"] and tc["registered"] == {"name": "garment-type-classifier", "version": "1"}
    assert tc["test"]["n"] > 0 and tc["test"]["accuracy"] >= 0.9
    assert (Path(t["model_dir"]).parent / "type_classifier" / "classifier.npz").exists()
    assert "type classifier:" in console

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    client = mlflow.tracking.MlflowClient(uri, registry_uri=uri)
    run_ = client.get_run(t["mlflow_run_id"])
    assert run_.data.params["epochs"] == "4" and run_.data.params["data.store"] == learn_store
    assert run_.data.params["model.feature"] == "hog"
    for key in ("train_loss", "val_m_from_s", "train_p_from_p", "lr", "seconds"):
        hist = client.get_metric_history(run_.info.run_id, key)
        assert sorted(m.step for m in hist) == [1, 2, 3, 4], key
    assert "test.sketch.mesh_vert_pct" in run_.data.metrics and "test.baseline.direct_s2m.mesh_vert_pct" in run_.data.metrics
    arts = {a.path for a in client.list_artifacts(run_.info.run_id)}
    assert {"evaluation.json", "history.json", "plots"} <= arts
    plots = {Path(a.path).name for a in client.list_artifacts(run_.info.run_id, "plots")}
    assert {"skirt_loss_curves.png", "skirt_error_histograms.png", "skirt_interpolation.png", "skirt_style_vs_hog.png"} <= plots
    mv = client.get_model_version_by_alias("garment-skirt", "candidate")
    assert str(mv.version) == "1"

    # the registered model gives exactly the outputs of the model before logging
    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.learn.model import GarmentModel
    from workflows import tracking as T

    before = GarmentModel.load(t["model_dir"])
    d, version = T.download_model(uri, "skirt", "candidate")
    after = GarmentModel.load(d)
    idx = index_store(learn_store, "skirt")
    s = read_samples(learn_store, "skirt", idx.test)
    assert np.array_equal(before.encode_sketch(s.sketches[:, 0]), after.encode_sketch(s.sketches[:, 0]))
    assert np.array_equal(before.from_params(s.params, s.material, s.betas), after.from_params(s.params, s.material, s.betas))
    pyf = mlflow.pyfunc.load_model("models:/garment-skirt@candidate")
    out = pyf.predict(s.sketches[:, 0].astype(np.float32) / 255.0)
    ref = before.decode(before.encode_sketch(s.sketches[:, 0]))
    np.testing.assert_allclose(out["verts"], np.stack([p.verts for p in ref]), atol=1e-6)
    assert out["params"].shape == (len(s), 11) and out["betas"].shape == (len(s), 10)

    # garment evaluate takes the registered model and prints the JSON Table 1
    e = run(["evaluate", "--store", learn_store, "--mlflow-uri", uri, "--alias", "candidate", "--json"], rtmp)
    assert e.returncode == 0, e.stderr[-3000:]
    table = json.loads(e.stdout)
    row = table["skirt"]
    for part in ("sketch", "params"):
        assert set(row[part]) >= {"mesh_pca_pct", "mesh_vert_pct", "body_betas_pct", "body_vert_pct",
                                  "garment_params_pct", "mesh_vert_mm"}
    assert set(row["baselines"]) == {"mean", "nearest_neighbour", "ridge_hog", "ridge_params", "direct_s2m"}
    for name in ("mean", "ridge_hog"):
        assert set(row["baselines"][name]["sketch"]) >= {"mesh_vert_pct", "mesh_vert_mm", "garment_params_pct"}
    assert row["sketch"] == pytest.approx(ev["sketch"])
    assert table["type_classifier"]["accuracy"] == pytest.approx(tc["test"]["accuracy"])
    assert table["type_classifier"]["n"] == tc["test"]["n"] and set(table["type_classifier"]["confusion"]) == {"kimono", "skirt"}
    assert str(client.get_model_version_by_alias("garment-type-classifier", "candidate").version) == "1"
    txt = run(["evaluate", "--store", learn_store, "--model", t["model_dir"]], rtmp)
    assert txt.returncode == 0 and "Table 1 (test split)" in txt.stdout and "nearest neighbour" in txt.stdout
    assert "type classifier (" in txt.stdout and "% of" in txt.stdout


def test_a_killed_training_run_resumes_from_its_last_checkpoint(learn_store, tmp_path, rtmp):
    """A run killed (SIGTERM, then SIGKILL) a few seconds after its first checkpoint goes on
    from its last checkpoint in the same run folder and finishes all 150 epochs. It
    checkpoints every 10th epoch: each checkpoint's report waits on Ray Train's controller
    (~1-2 s), so a checkpoint per epoch spent ~4 minutes in reports alone; the remaining 14
    checkpoints still take far longer than the 3 s before the kill."""
    cfg = write_config(tmp_path / "r.json", learn_store, tmp_path, epochs=150, style_epochs=2, mlflow_uri="off",
                       checkpoint_every=10)
    cmd = [sys.executable, "-m", "workflows.train", "--config", str(cfg)]
    proc = subprocess.Popen(cmd, env=env_for(rtmp), cwd=rtmp, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    runs = tmp_path / "runs"
    t0 = time.monotonic()
    try:
        while not list(runs.glob("*/checkpoint_*")):
            assert proc.poll() is None, "training ended before a checkpoint was written"
            assert time.monotonic() - t0 < 300, "no checkpoint within 300 s"
            time.sleep(0.5)
        time.sleep(3.0)  # a few more epochs
    finally:
        kill_group(proc)  # SIGTERM, then SIGKILL: the driver, its Ray and the Train workers
    folders = [p for p in runs.iterdir() if p.is_dir()]
    assert len(folders) == 1 and not (folders[0] / "garment_done.json").exists()
    r = subprocess.run(cmd + ["--json", "--verbose"], env=env_for(rtmp), cwd=rtmp, capture_output=True, text=True,
                       timeout=600)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-4000:]
    assert "resumed after epoch" in out
    # --verbose shows Ray Train's own lines, one per checkpoint and per report
    assert "Checkpoint successfully created" in out and "Reporting training result" in out
    resumed_at = int(out.split("resumed after epoch ")[1].split()[0])
    assert 10 <= resumed_at < 150 and resumed_at % 10 == 0  # at a checkpoint, not at the start
    rep = json.loads(r.stdout)  # --json: stdout is the JSON alone
    assert rep["types"]["skirt"]["resumed"] and rep["types"]["skirt"]["epochs_run"] == 150
    assert (folders[0] / "garment_done.json").exists()
    assert [p for p in runs.iterdir() if p.is_dir()] == folders  # the same run folder, continued


def test_retraining_promotes_only_a_better_model(learn_store, tmp_path, rtmp):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    bad = write_config(tmp_path / "bad.json", learn_store, tmp_path, epochs=1, lr=1e-7, style_epochs=1, baseline=False)
    # 60 epochs with two checkpoints: the model is what is compared, and a checkpoint per
    # epoch cost ~1-2 s of waiting on Ray Train's controller each
    good = write_config(tmp_path / "good.json", learn_store, tmp_path, epochs=60, style_epochs=1, baseline=False,
                        checkpoint_every=30)

    def retrain(cfg):
        r = run(["--config", str(cfg), "--json"], rtmp, module="workflows.retrain")
        assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
        return json.loads(r.stdout[r.stdout.index("{"):])["skirt"]

    first = retrain(bad)  # nothing in production yet: the first model is promoted
    assert first["promoted"] and first["previous_production"] is None
    second = retrain(good)
    assert second["promoted"] and second["previous_production"] == first["version"]
    assert second["candidate_error"] < second["production_error"]
    third = retrain(bad)
    assert not third["promoted"] and third["candidate_error"] >= third["production_error"]
    client = mlflow.tracking.MlflowClient(uri, registry_uri=uri)
    prod = client.get_model_version_by_alias("garment-skirt", "production")
    assert str(prod.version) == second["version"]
    assert str(client.get_model_version_by_alias("garment-skirt", "candidate").version) == third["version"]
    tags3 = client.get_model_version("garment-skirt", third["version"]).tags
    assert tags3["retrain_decision"].startswith("kept out: test mesh_vert_pct")
    tags1 = client.get_model_version("garment-skirt", first["version"]).tags
    assert tags1["replaced_by"] == second["version"] and "production_until" in tags1
    # the type classifier is retrained each time (the same store and seed: the same one) and moves
    # to production unless less accurate on the test sketches than the one there
    tc = client.get_model_version_by_alias("garment-type-classifier", "production")
    assert str(tc.version) == "3" and tc.tags["production_reason"].startswith("test accuracy 100.00 % >= production's")
    # rollback: move the alias back by hand
    r = run(["--mlflow-uri", uri, "--promote", f"skirt={first['version']}"], rtmp, module="workflows.retrain")
    assert r.returncode == 0, r.stderr
    assert str(client.get_model_version_by_alias("garment-skirt", "production").version) == first["version"]


def test_ray_job_submit_trains_against_a_loopback_head(head, learn_store, tmp_path):
    url, env = head
    cfg = write_config(tmp_path / "job.json", learn_store, tmp_path, epochs=3, style_epochs=2, workers=2)
    r = subprocess.run(
        [str(BIN / "ray"), "job", "submit", "--address", url, "--working-dir", str(REPO), "--",
         "python", "-m", "workflows.train", "--config", str(cfg)],
        env=env, cwd=REPO, capture_output=True, text=True, timeout=600)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-4000:]
    assert "succeeded" in out and "training finished" in out
    assert "2 worker(s)" in out and "epoch 3/3" in out
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    client = mlflow.tracking.MlflowClient(uri, registry_uri=uri)
    assert str(client.get_model_version_by_alias("garment-skirt", "candidate").version) == "1"


@pytest.mark.parametrize("case", ["missing_store", "no_ok_samples", "type_not_in_store", "bad_value", "unknown_key",
                                  "not_a_mapping"])
def test_bad_training_input_is_one_clear_line(case, learn_store, failed_store, tmp_path, rtmp):
    kw = {"missing_store": {"store": str(tmp_path / "none.zarr")}, "no_ok_samples": {"store": failed_store},
          "type_not_in_store": {"garment_types": ["shirt"]}, "bad_value": {"batch_size": 1},
          "unknown_key": {"epochz": 3}}.get(case, {})
    store = kw.pop("store", learn_store)
    cfg = write_config(tmp_path / "c.json", store, tmp_path, **kw)
    if case == "not_a_mapping":
        cfg.write_text("[1, 2, 3]")
    r = run(["train", "--config", str(cfg)], rtmp, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("garment train: error:"), r.stderr
    assert "Traceback" not in r.stderr
    expect = {"missing_store": "no dataset store", "no_ok_samples": "no ok skirt samples",
              "type_not_in_store": "no 'shirt' samples", "bad_value": "batch_size", "unknown_key": "epochz",
              "not_a_mapping": "mapping"}[case]
    assert expect in lines[0]
    assert not (tmp_path / "runs").exists()  # nothing was started


def test_a_read_only_store_folder_is_left_alone(tmp_path, monkeypatch):
    """Checkpoints and the MLflow store go to ./out when the store's folder has no write
    bits, even for root (os.access says yes to root)."""
    from workflows import tracking as T

    shared = tmp_path / "shared"
    (shared / "data.zarr").mkdir(parents=True)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert T.writable_dir_near(str(shared / "data.zarr")) == shared
    shared.chmod(0o555)
    try:
        assert T.writable_dir_near(str(shared / "data.zarr")) == (work / "out").resolve()
        assert T.resolve_uri(None, str(shared / "data.zarr")) == f"sqlite:///{(work / 'out').resolve() / 'mlflow.db'}"
    finally:
        shared.chmod(0o755)


def test_the_embedded_dashboard_port_is_free_and_outside_the_ephemeral_range():
    """The port chosen for the embedded Ray's dashboard cannot be taken by the sockets that
    other processes bind to 0 while Ray starts (CI lost a training run to that race)."""
    import socket

    from workflows.ports import CHOSEN_PORTS, ephemeral_ports, free_loopback_port

    eph = ephemeral_ports()
    assert eph.start > 20000  # Linux's default 32768-60999, or what this machine set
    ports = [free_loopback_port() for _ in range(20)]
    for p in ports:
        assert p not in eph and p in CHOSEN_PORTS, p
        with socket.socket() as s:
            s.bind(("127.0.0.1", p))  # free when returned
