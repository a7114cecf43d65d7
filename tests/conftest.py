"""Shared fixtures: a synthetic dataset store for the learning tests, a Ray head on loopback,
the designers' service; and how the suite is spread over parallel workers."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest


@contextlib.contextmanager
def local_ray(num_cpus: int = 2):
    """A local Ray with its temp files in a short private dir (socket paths are
    length-limited); yields its GCS address and shuts it down after."""
    import ray

    tmp = tempfile.mkdtemp(prefix="gray", dir="/tmp")
    saved = {k: os.environ.get(k) for k in ("TMPDIR", "RAY_TMPDIR", "RAY_USAGE_STATS_ENABLED", "MLFLOW_DISABLE_TELEMETRY")}
    os.environ.update(TMPDIR=tmp, RAY_TMPDIR=tmp, RAY_USAGE_STATS_ENABLED="0", MLFLOW_DISABLE_TELEMETRY="true")
    if ray.is_initialized():
        ray.shutdown()
    ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, _temp_dir=os.path.join(tmp, "ray"),
             log_to_driver=False)
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        shutil.rmtree(tmp, ignore_errors=True)


REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def ctrl_c_default() -> None:
    """``preexec_fn`` for a child a test will Ctrl-C (SIGINT): the default
    disposition, as in a terminal. A pytest started in the background (``cmd &``
    from a script, nohup) has SIGINT ignored, every child inherits that, and
    Python then leaves it ignored, so the test's Ctrl-C would do nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


_HANDED_OUT: set[int] = set()


def free_port() -> int:
    """A free loopback port that sockets bound to 0 elsewhere cannot take before it is used,
    and not one this process was given before (a head's ports are chosen together)."""
    from workflows.ports import free_loopback_port

    port = free_loopback_port(_HANDED_OUT)
    _HANDED_OUT.add(port)
    return port


def write_synthetic_store(url: str, counts: dict, *, seed: int = 3, test_fraction: float = 0.2, failed_every: int = 0,
                          all_failed: bool = False) -> None:
    """A real store (the dataset module's own schema, writes and split) whose "drapes" are the
    sewn garments placed round their bodies without simulating (``garment_ops.drape.placement``):
    real parameters, materials, bodies, template topology and sketches, at a fraction of a
    second per sample. The shape is a smooth function of (G, B), so it is learnable; the
    material does not change it. ``failed_every`` k marks every k-th sample failed."""
    from garment_ops.dataset import store as S
    from garment_ops.dataset.samples import SampleRecord, write_sample
    from garment_ops.dataset.config import from_dict
    from garment_ops.dataset.specs import make_spec
    from garment_ops.drape.placement import place
    from garment_ops.drape.sewing import sew, weld_output
    from garment_ops.patterns import params as P
    from garment_ops.sketch import SketchConfig, render_sketch

    n = max(counts.values())
    cfg = from_dict({"garment_types": list(counts), "samples_per_type": n, "resolution": "coarse",
                     "sketches_per_drape": 2, "sketch_size": 224, "seed": seed, "test_fraction": test_fraction,
                     "store": url, "mlflow_uri": "off"})
    S.prepare(cfg, url, "synthetic-test-store")
    root = S.open_root(url, "r+")
    scfg = SketchConfig(size=224)
    for t, k in counts.items():
        grp = root[t]
        for i in range(n):
            spec = make_spec(cfg, t, i)
            if all_failed or i >= k or (failed_every and i % failed_every == failed_every - 1):
                write_sample(grp, i, SampleRecord(S.FAILED, "penetration", spec.seed))
                continue
            sewn = sew(spec.sample)
            x, _ = place(spec.sample, sewn, spec.body.verts)
            verts, _ = weld_output(sewn, x)
            faces = np.asarray(spec.sample.mesh.faces)
            sk = np.stack([render_sketch(verts, faces, scfg, augment_seed=a) for a in spec.augment_seeds])
            write_sample(grp, i, SampleRecord(
                S.OK, "", spec.seed, P.to_vector(spec.sample.params), P.to_vector(spec.sample.material), spec.betas,
                verts.astype(np.float32), np.asarray(spec.sample.mesh.uv, np.float32), sk))


@pytest.fixture(scope="session")
def learn_store(tmp_path_factory) -> str:
    """40 skirts (every 10th failed) and 16 kimonos, synthetic drapes (see write_synthetic_store)."""
    pytest.importorskip("zarr")
    url = str(tmp_path_factory.mktemp("learn") / "synthetic.zarr")
    write_synthetic_store(url, {"skirt": 40, "kimono": 16}, failed_every=10)
    return url


@pytest.fixture(scope="session")
def failed_store(tmp_path_factory) -> str:
    """A store whose every sample failed."""
    pytest.importorskip("zarr")
    url = str(tmp_path_factory.mktemp("learnfail") / "failed.zarr")
    write_synthetic_store(url, {"skirt": 3}, all_failed=True)
    return url


@pytest.fixture(scope="module")
def head():
    """A blocking ``ray start --head`` in its own process group on loopback (its own temp dir
    and free ports); killed (only it) at the end. Yields (dashboard URL, env for ray CLI calls)."""
    pytest.importorskip("ray")
    tmp = tempfile.mkdtemp(prefix="ghead", dir="/tmp")
    gcs, dash = free_port(), free_port()
    # the agent's ports too: its HTTP port (the one jobs are submitted through) is 52365 by
    # default, and another Ray on the machine (the service a parallel worker runs) may hold it:
    # the agent then runs without HTTP and no job is ever accepted
    agent = [f"--dashboard-agent-listen-port={free_port()}", f"--dashboard-agent-grpc-port={free_port()}",
             f"--runtime-env-agent-port={free_port()}", f"--metrics-export-port={free_port()}"]
    env = {**os.environ, "TMPDIR": tmp, "RAY_TMPDIR": tmp, "RAY_USAGE_STATS_ENABLED": "0",
           "RAY_AUTH_MODE": "disabled", "MLFLOW_DISABLE_TELEMETRY": "true",
           "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    env.pop("RAY_ADDRESS", None)
    proc = subprocess.Popen(
        [str(BIN / "ray"), "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={gcs}",
         "--dashboard-host=127.0.0.1", f"--dashboard-port={dash}", "--num-cpus=2", f"--temp-dir={tmp}/ray",
         "--disable-usage-stats", "--include-dashboard=true", *agent],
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
    _wait_for_job_agent(url, proc, t0)
    yield url, env
    kill_group(proc)
    shutil.rmtree(tmp, ignore_errors=True)


def _wait_for_job_agent(url: str, proc: subprocess.Popen, t0: float) -> None:
    """Until the head accepts a job. Its dashboard answers before the head node's job agent
    has registered; a submission then waits 10 s and fails with "No available agent to
    submit job, please try again later" (seen under load). A no-op job
    accepted means the agent is there."""
    import json

    body = json.dumps({"entrypoint": "true"}).encode()
    while True:
        req = urllib.request.Request(f"{url}/api/jobs/", data=body, headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=30) as r:
                if r.status == 200:
                    return
        except OSError:  # HTTPError 500 "No available agent" is an OSError too
            pass
        if proc.poll() is not None or time.monotonic() - t0 > 180:
            kill_group(proc)
            pytest.fail("ray start --head: its job agent did not come up")
        time.sleep(1.0)


def kill_group(proc: subprocess.Popen) -> None:
    """Stop a process started with start_new_session=True and everything it started."""
    for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 10)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(wait)
        except subprocess.TimeoutExpired:
            pass


# ---------------------------------------------------------------- the designers' service


def train_small(store: str, garment_type: str, out: Path, *, epochs: int = 40, seed: int = 0):
    """A small shape-space model of one type trained in this process on a store (seconds)."""
    from garment_ops.learn.config import TrainConfig
    from garment_ops.learn.data import index_store
    from garment_ops.learn.model import ModelConfig
    from garment_ops.learn.train import train_local

    cfg = TrainConfig(store=store, garment_types=(garment_type,), epochs=epochs, batch_size=16, patience=0,
                      style_epochs=40, seed=seed, baseline=False, model=ModelConfig(s2l_width=128, n_pca=24))
    idx = index_store(store, garment_type, val_fraction=cfg.val_fraction, seed=cfg.seed)
    res, _ = train_local(idx, cfg)
    return res.model.save(out)


def register_models(uri: str, dirs: dict) -> dict:
    """Log and register saved models ({type: dir}) in the MLflow store at ``uri`` the way
    ``garment train`` does; returns {type: version}."""
    import mlflow

    from garment_ops.learn.model import GarmentModel
    from workflows import tracking as T

    T.setup(uri, "serve-tests")
    out = {}
    for t, d in dirs.items():
        with mlflow.start_run(run_name=f"serve-test-{t}"):
            out[t] = T.log_model(Path(d), GarmentModel.load(d), register=True)["version"]
    return out


@pytest.fixture(scope="session")
def serve_registry(learn_store, tmp_path_factory):
    """An MLflow store with small skirt and kimono models and the type classifier registered,
    all @production. Yields {"uri", "dirs": {type: model dir}, "versions": {type: version},
    "root", "store", "classifier": what train_classifier returned}."""
    pytest.importorskip("torch")
    pytest.importorskip("mlflow")
    from workflows.retrain import set_production

    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    root = tmp_path_factory.mktemp("serve")
    dirs = {t: train_small(learn_store, t, root / "models" / t) for t in ("skirt", "kimono")}
    uri = f"sqlite:///{root / 'mlflow.db'}"
    versions = register_models(uri, dirs)
    for t, v in versions.items():
        set_production(uri, t, v, "serve tests")
    # the type classifier of the same store, registered the way garment train does (seconds)
    from workflows.type_classifier import KEY, train_classifier

    tc = train_classifier(learn_store, uri=uri, log=lambda *_: None)
    set_production(uri, KEY, tc["registered"]["version"], "serve tests")
    return {"uri": uri, "dirs": dirs, "versions": versions, "root": root, "store": learn_store,
            "classifier": tc}


def start_service(uri: str, *, extra: tuple = (), timeout: float = 240.0):
    """``garment serve`` in its own process group on a free loopback port (its own Ray in
    its own temp dir). Returns (proc, base URL ending in /, temp dir)."""
    tmp = tempfile.mkdtemp(prefix="gsrv", dir="/tmp")
    port = free_port()
    env = {**os.environ, "TMPDIR": tmp, "RAY_TMPDIR": tmp, "RAY_USAGE_STATS_ENABLED": "0",
           "MLFLOW_DISABLE_TELEMETRY": "true", "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}
    env.pop("RAY_ADDRESS", None)
    log = open(Path(tmp) / "serve.log", "w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "garment_ops.cli", "serve", "--mlflow-uri", uri, "--port", str(port),
         "--num-cpus", "2", *extra],
        env=env, cwd=tmp, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}/"
    t0 = time.monotonic()
    while True:
        # up = /readyz answers 200 *and* the command has printed its start-up line: /readyz can
        # answer while the command is still asking the models' summary for that line, and a
        # signal sent in between would find a command that never said it was up (CI, stop 23)
        try:
            with urllib.request.urlopen(url + "readyz", timeout=5) as r:
                if r.status == 200 and "is up at" in (Path(tmp) / "serve.log").read_text():
                    break
        except OSError:
            pass
        if proc.poll() is not None or time.monotonic() - t0 > timeout:
            kill_group(proc)
            text = (Path(tmp) / "serve.log").read_text()[-4000:]
            shutil.rmtree(tmp, ignore_errors=True)
            pytest.fail(f"garment serve did not come up:\n{text}")
        time.sleep(1.0)
    return proc, url, tmp


@pytest.fixture(scope="session")
def service(serve_registry):
    """The real service (Ray Serve, FastAPI, the registry's @production models) on a free
    loopback port, started once for the session and shared by the modules of the
    ``service`` group (test_serve, test_serve_faults, test_ui, test_ui_views, test_fuzz_api: one worker runs them all, see
    ``pytest_collection_modifyitems``). Tests that move the alias put it back before they
    end. Yields {"url", "uri", "proc", "log", ...registry}."""
    pytest.importorskip("ray")
    pytest.importorskip("fastapi")
    proc, url, tmp = start_service(serve_registry["uri"], extra=("--reload-interval", "3"))
    yield {**serve_registry, "url": url, "proc": proc, "log": Path(tmp) / "serve.log"}
    kill_group(proc)
    shutil.rmtree(tmp, ignore_errors=True)


# ---------------------------------------------------------------- parallel workers

SHARED_GROUPS = {"test_serve": "service", "test_serve_faults": "service", "test_serve_batch": "service",
                 "test_contact": "service", "test_ui": "service", "test_ui_views": "service", "test_fuzz_api": "service"}
"""Modules that share a session fixture run on one worker (pyproject's ``-n 2 --dist
loadgroup``): the service is started once, not once per module or per worker."""

PER_TEST = {"test_learn_workflow"}
"""Modules whose tests share no module fixture worth keeping together and are long each
(separate training runs): their tests are spread over the workers one by one."""

LONGEST_FIRST = ("test_learn_workflow", "test_drape", "service", "test_workflow_build", "test_workflow_job",
                 "test_studio", "test_equilibrium", "test_store_safety", "test_drape_budget", "test_retarget",
                 "test_learn", "test_bad_inputs")
"""Groups in the order they are handed to the workers, longest first (``--durations`` of
the whole suite), so that no long group starts last; the rest follow in file order."""


def pytest_collection_modifyitems(config, items):
    """Every module is one xdist group (its module fixtures are built once, on one worker),
    modules sharing a session fixture are one group (SHARED_GROUPS), the tests of PER_TEST
    modules are groups of their own, and groups go out longest first. The order within a
    module is unchanged; without xdist this only reorders whole modules."""
    rank = {g: i for i, g in enumerate(LONGEST_FIRST)}
    first_seen: dict = {}
    keyed = []
    for pos, item in enumerate(items):
        mod = item.module.__name__.rpartition(".")[2] if item.module else item.nodeid
        family = SHARED_GROUPS.get(mod, mod)
        group = f"{mod}::{item.originalname}" if mod in PER_TEST else family
        item.add_marker(pytest.mark.xdist_group(group))
        first_seen.setdefault(family, pos)
        keyed.append(((rank.get(family, len(rank)), first_seen[family], pos), item))
    items[:] = [item for _, item in sorted(keyed, key=lambda k: k[0])]
