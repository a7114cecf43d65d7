"""Dataset builds on a local Ray started here: a tiny build of all three types,
the store read back, MLflow, CLI info/show, resume after Ctrl-C without
re-simulating, growing, and a worker killed mid-build.

Drapes use the tiny config's short settings (about a second each at coarse
resolution), so most samples end "failed" with a reason: the tests check that
every sample ends ok or failed-with-reason, never how many are ok.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("mlflow")
pytest.importorskip("zarr")
pytest.importorskip("newton")

from conftest import ctrl_c_default, local_ray  # noqa: E402
from garment_ops.dataset import config as C  # noqa: E402
from garment_ops.dataset import store as S  # noqa: E402
from garment_ops.dataset.samples import read_sample  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TINY = REPO / "configs" / "tiny.yaml"


@pytest.fixture(scope="module")
def ray_cluster():
    """A local 2-CPU Ray (conftest.local_ray)."""
    with local_ray() as address:
        yield address


def tiny(tmp_path, **kw):
    base = {"store": str(tmp_path / "ds.zarr"), "mlflow_uri": f"sqlite:///{tmp_path / 'mlflow.db'}",
            "progress_interval_s": 1.0}
    base.update(kw)
    return C.load_config(TINY, **base)


def assert_consistent(url: str) -> dict:
    """Every finished sample has all its arrays; returns {type: status array}."""
    root = S.open_root(url)
    out = {}
    for t in root.attrs["identity"]["garment_types"]:
        grp = root[t]
        status = grp["status"][:]
        reason = grp["reason"][:]
        codes = grp.attrs["reason_codes"]
        n_v = grp.attrs["n_vertices"]
        for i in np.flatnonzero(status != S.PENDING):
            stats = grp["stats"][i]
            assert np.isfinite(grp["finished_at"][i]) and int(grp["seed"][i]) != 0
            if status[i] == S.OK:
                assert codes[reason[i]] == ""
                v = grp["verts"][i]
                assert v.shape == (n_v, 3) and np.isfinite(v).all()
                sk = grp["sketches"][i]
                assert (sk < 128).any(), "an ok sample has drawn lines in every sketch"
                assert np.isfinite(grp["params"][i]).all() and np.isfinite(grp["betas"][i]).all()
                assert np.isfinite(stats[: len(S.TIMING_STATS)]).all()
            else:
                assert codes[reason[i]] != "", f"{t} {i} failed without a reason"
        out[t] = status
    return out


# ---------------------------------------------------------------- tiny build, read back, MLflow, CLI


@pytest.fixture(scope="module")
def tiny_build(ray_cluster, tmp_path_factory):
    from workflows.build_dataset import run_build

    tmp = tmp_path_factory.mktemp("tiny")
    cfg = tiny(tmp)
    report = run_build(cfg, tty=False)
    return cfg, report, tmp


def test_tiny_build_all_three_types(tiny_build):
    cfg, report, _ = tiny_build
    assert report.status == "finished"
    assert report.ok + report.failed == 3 * cfg.samples_per_type
    # a build on a Ray it did not start leaves that Ray running (its hung-task watch once
    # rebound the flag that says "we started Ray" and shut the caller's cluster down)
    assert ray.is_initialized() and all(n["Alive"] for n in ray.nodes())
    statuses = assert_consistent(cfg.store)
    assert set(statuses) == {"shirt", "skirt", "kimono"}
    root = S.open_root(cfg.store)
    for t, status in statuses.items():
        assert len(status) == cfg.samples_per_type and (status != S.PENDING).all()
        grp = root[t]
        assert (grp["sim_count"][:] == 1).all()
        drawn = [i for i in range(len(status)) if np.isfinite(grp["verts"][i]).all()]
        assert drawn, f"no {t} drape has vertices"
        for i in drawn:  # template shape, metres: a garment is between 10 cm and 2 m tall
            v = grp["verts"][i]
            assert v.shape == (grp.attrs["n_vertices"], 3)
            assert 0.1 < np.ptp(v[:, 2]) < 2.0
            assert grp["sketches"][i].shape == (cfg.sketches_per_drape, cfg.sketch_size, cfg.sketch_size)
            assert np.isfinite(grp["uv"][i]).all()


def test_store_reads_back_with_schema_and_attributes(tiny_build):
    cfg, _, _ = tiny_build
    from garment_ops.patterns import GARMENTS, specs, template

    root = S.open_root(cfg.store)
    assert root.attrs["schema"] == S.SCHEMA and root.attrs["schema_version"] == S.SCHEMA_VERSION
    assert C.from_dict(root.attrs["config"]) == cfg.replace(store=S.normalise_url(cfg.store))
    assert root.attrs["code_version"].startswith("0.")
    assert root.attrs["builds"][-1]["status"] == "finished"
    for t in cfg.garment_types:
        grp = root[t]
        tpl = template(t, cfg.resolution)
        assert np.array_equal(np.asarray(grp.attrs["template_faces"]), tpl.faces)
        assert grp.attrs["param_names"] == [s.name for s in specs(GARMENTS[t].params_cls)]
        assert grp["params"].shape == (cfg.samples_per_type, len(grp.attrs["param_names"]))
        for name in S.TASK_ARRAYS:
            assert grp[name].chunks[0] == 1
        rec = read_sample(cfg.store, t, 0)
        assert rec["status"] in ("ok", "failed") and rec["seed"] == int(grp["seed"][0])
        assert set(rec["params"]) == set(grp.attrs["param_names"])


def test_mlflow_run_has_params_metrics_and_artifacts(tiny_build):
    import mlflow
    from mlflow import MlflowClient

    cfg, report, tmp = tiny_build
    client = MlflowClient(tracking_uri=cfg.mlflow_uri)
    run = client.get_run(report.run_id)
    assert run.info.status == "FINISHED"
    p = run.data.params
    assert p["samples_per_type"] == str(cfg.samples_per_type) and p["seed"] == str(cfg.seed)
    assert p["resolution"] == cfg.resolution and p["drape.max_frames"] == "20"
    m = run.data.metrics
    assert m["samples_done"] == 3 * cfg.samples_per_type and m["samples_per_min"] > 0
    assert sum(v for k, v in m.items() if k.startswith("failed.")) == m["samples_failed"] == report.failed
    assert 0 <= m["share.outside_sim_render"] <= 1
    arts = {a.path for a in client.list_artifacts(report.run_id)}
    assert {"contact_sheet.png", "failures.json", "summary.json"} <= arts
    local = Path(mlflow.artifacts.download_artifacts(run_id=report.run_id, artifact_path="failures.json",
                                                     tracking_uri=cfg.mlflow_uri, dst_path=str(tmp / "dl")))
    fails = json.loads(local.read_text())
    assert len(fails) == report.failed and all(f["reason"] for f in fails)


def _garment(*args, env=None):
    return subprocess.run([sys.executable, "-m", "garment_ops.cli", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=120, env=env)


def test_cli_info_and_show(tiny_build):
    cfg, report, tmp = tiny_build
    r = _garment("dataset", "info", cfg.store, "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["totals"]["samples"] == 6 and info["totals"]["pending"] == 0
    assert info["totals"]["ok"] + info["totals"]["failed"] == 6
    for t in ("shirt", "skirt", "kimono"):
        per = info["types"][t]
        assert per["split"]["train"]["samples"] + per["split"]["test"]["samples"] == 2
        assert sum(per["failure_reasons"].values()) == per["failed"]
    text = _garment("dataset", "info", cfg.store)
    assert text.returncode == 0 and "kimono" in text.stdout and "failure reasons" in text.stdout
    root = S.open_root(cfg.store)
    i = next(i for i in range(2) if np.isfinite(root["skirt"]["verts"][i]).all())
    out = tmp / "show"
    r = _garment("dataset", "show", cfg.store, "skirt", str(i), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert {"drape.obj", "body.obj", "sketch.png", "report.json"} <= {p.name for p in out.iterdir()}
    rep = json.loads((out / "report.json").read_text())
    assert rep["status"] in ("ok", "failed") and rep["index"] == i and len(rep["betas"]) == 10
    import trimesh

    mesh = trimesh.load(out / "drape.obj", process=False)
    assert len(mesh.vertices) == root["skirt"].attrs["n_vertices"]
    bad = _garment("dataset", "show", cfg.store, "skirt", "99", "--out", str(out))
    assert bad.returncode == 2 and "out of range" in bad.stderr


# ---------------------------------------------------------------- resume, grow


def _wait_finished(url: str, t: str, n: int, proc, timeout: float = 240.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            raise AssertionError(f"build exited early: {proc.stdout.read() if proc.stdout else ''}")
        try:
            if (S.open_root(url)[t]["status"][:] != S.PENDING).sum() >= n:
                return
        except Exception:  # noqa: BLE001 - the store is being created
            pass
        time.sleep(0.3)
    proc.kill()
    out = proc.communicate(timeout=30)[0] if proc.stdout else ""
    raise AssertionError(f"no sample finished in {timeout:.0f} s; the build printed:\n{out[-4000:]}")


def test_resume_after_ctrl_c_never_resimulates_and_growing_appends(ray_cluster, tmp_path):
    from workflows.build_dataset import run_build

    cfg_file = tmp_path / "cfg.json"
    cfg_file.write_text(json.dumps({**json.loads(json.dumps(C.load_config(TINY).to_dict())), "garment_types": ["skirt"],
                                    "samples_per_type": 6, "store": str(tmp_path / "ds.zarr"), "mlflow_uri": "off"}))
    cfg = C.load_config(cfg_file)
    env = {**os.environ, "RAY_ADDRESS": ray_cluster, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "workflows.build_dataset", "--config", str(cfg_file)],
                            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=ctrl_c_default)
    try:
        _wait_finished(cfg.store, "skirt", 2, proc)
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, out
    assert "interrupted" in out
    status = assert_consistent(cfg.store)["skirt"]
    done = np.flatnonzero(status != S.PENDING)
    assert 2 <= len(done) < 6, "the interruption left samples to resume"
    grp = S.open_root(cfg.store)["skirt"]
    stamp = grp["finished_at"][:].copy()
    assert (grp["sim_count"][:][done] == 1).all()

    report = run_build(cfg, tty=False)  # the same build again: continues
    assert report.status == "finished" and report.ok + report.failed == 6 - len(done)
    status = assert_consistent(cfg.store)["skirt"]
    assert (status != S.PENDING).all()
    grp = S.open_root(cfg.store)["skirt"]
    assert np.array_equal(grp["finished_at"][:][done], stamp[done]), "a finished sample was written again"
    assert (grp["sim_count"][:][done] == 1).all(), "a finished sample was simulated again"
    assert (grp["sim_count"][:] >= 1).all()

    again = run_build(cfg, tty=False)  # nothing left: nothing simulated
    assert again.submitted == 0
    stamp = grp["finished_at"][:].copy()
    grown = run_build(cfg.replace(samples_per_type=8), tty=False)  # growing appends
    assert grown.submitted == 2
    grp = S.open_root(cfg.store)["skirt"]
    assert grp["status"].shape == (8,) and (grp["status"][:] != S.PENDING).all()
    assert np.array_equal(grp["finished_at"][:6], stamp[:6])
    # the same seed gives the same sample: index 6 is what a fresh 8-sample build makes
    from garment_ops.dataset.specs import make_spec

    spec = make_spec(cfg, "skirt", 6)
    assert int(grp["seed"][6]) == spec.seed and np.allclose(grp["betas"][6], spec.betas)


# ---------------------------------------------------------------- faults


def _wait_started(url: str, t: str, stop: threading.Event) -> None:
    """Until a task of this store has recorded its start."""
    while not stop.is_set():
        try:
            if np.isfinite(S.open_root(url)[t]["started_at"][:]).any():
                return
        except Exception:  # noqa: BLE001 - the store is being created
            pass
        time.sleep(0.05)


def _build_while_killing(cfg, garment_type: str, mid_drape_s: float):
    """Run a build while a thread kills one simulation worker of it (of this module's
    Ray only: a parallel test worker may be running a build of its own).

    The killer waits until a task of this build has started; with
    ``mid_drape_s`` > 0 it waits that long and kills the worker only if it is
    still simulating (an idle worker is no test). Returns (report, killed pids).
    """
    import psutil

    from workflows.build_dataset import run_build

    killed: list[int] = []
    stop = threading.Event()
    ours = os.environ["RAY_TMPDIR"]  # the module's Ray (ray_cluster); other tests' Rays run beside it

    def simulating(p) -> bool:
        return " ".join(p.cmdline() or []).startswith("ray::simulate_sample")

    def of_this_ray(p) -> bool:
        try:
            return p.environ().get("RAY_TMPDIR") == ours
        except (psutil.AccessDenied, psutil.NoSuchProcess):
            return False

    def killer():
        _wait_started(cfg.store, garment_type, stop)
        while not stop.is_set() and not killed:
            for p in psutil.process_iter(["pid", "cmdline"]):
                if " ".join(p.info["cmdline"] or []).startswith("ray::simulate_sample") and of_this_ray(p):
                    try:
                        if mid_drape_s > 0:
                            time.sleep(mid_drape_s)
                            if not simulating(p):
                                continue  # it finished meanwhile
                        p.kill()
                        killed.append(p.info["pid"])
                    except psutil.NoSuchProcess:
                        continue
                    break
            time.sleep(0.02)

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    try:
        report = run_build(cfg, tty=False)
    finally:
        stop.set()
        th.join(5)
    return report, killed


def test_worker_killed_mid_build_still_completes(ray_cluster, tmp_path):
    cfg = tiny(tmp_path, garment_types=["kimono", "skirt"], samples_per_type=3, mlflow_uri="off")
    report, killed = _build_while_killing(cfg, "kimono", mid_drape_s=0.5)
    assert killed, "the test never saw a simulation worker to kill"
    assert report.status == "finished" and report.ok + report.failed == 6
    assert "worker_lost" not in report.reasons, "one kill is absorbed by the task's retries"
    statuses = assert_consistent(cfg.store)
    assert all((s != S.PENDING).all() for s in statuses.values())


def test_a_sample_past_its_hard_timeout_is_cancelled_and_recorded(ray_cluster, tmp_path):
    # a drape that cannot settle before 2,000 frames, and a hard limit of 6 s
    cfg = tiny(tmp_path, garment_types=["skirt"], samples_per_type=1, mlflow_uri="off", time_budget_s=300,
               drape={"substeps": 4, "min_frames": 2000, "max_frames": 2000}, hard_timeout_s=6)
    from workflows.build_dataset import run_build

    report = run_build(cfg, tty=False)
    assert report.status == "finished" and report.reasons == {"hard_timeout": 1}
    grp = S.open_root(cfg.store)["skirt"]
    assert grp["status"][0] == S.FAILED and grp.attrs["reason_codes"][grp["reason"][0]] == "hard_timeout"
    assert_consistent(cfg.store)


def test_a_sample_whose_worker_keeps_dying_is_failed_with_worker_lost(ray_cluster, tmp_path):
    # no retries: the one kill is final for its sample
    cfg = tiny(tmp_path, garment_types=["skirt"], samples_per_type=2, mlflow_uri="off", max_task_retries=0)
    report, killed = _build_while_killing(cfg, "skirt", mid_drape_s=0.0)
    assert killed
    assert report.status == "finished" and report.reasons.get("worker_lost", 0) >= 1
    statuses = assert_consistent(cfg.store)
    assert (statuses["skirt"] != S.PENDING).all()
