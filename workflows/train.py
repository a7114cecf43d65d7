"""Train the shared shape space on Ray Train: ``python -m workflows.train --config FILE``.

Runs embedded (no address: a local Ray with enough CPUs for the workers) and under
``ray job submit`` (RAY_ADDRESS is set, or ``--address``). For each garment type:

1. the driver indexes the store (ok samples, the store's split, a seeded validation
   part of the train split) and fits the mesh PCA on the training part;
2. a ``TorchTrainer`` (DDP over ``workers`` CPU workers, or GPUs with ``use_gpu``) runs
   :func:`train_loop_per_worker`: each worker reads its own shard of the store (an
   fsspec URL works the same), trains with the joint loss and reports every epoch;
   rank 0 checkpoints each epoch through Ray Train and logs the epoch's losses, learning
   rate and time into the type's MLflow run, which the driver created. A run that is
   stopped and submitted again resumes from its last checkpoint (same run folder);
3. the driver evaluates the final model on the test split (Table 1 and both baselines),
   logs the evaluation, plots and the model (pyfunc with a signature), registers it as
   ``garment-<type>`` and gives the new version the alias ``candidate``;
4. when the store holds two garment types or more, the driver fits the type classifier on
   every type's training sketches (seconds; :mod:`workflows.type_classifier`), logs it in
   its own run and registers it as ``garment-type-classifier@candidate`` (and saves it as
   ``type_classifier/`` beside each ``model/`` folder).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from garment_ops.errors import GarmentError
from garment_ops.learn.config import TrainConfig, load_config

from . import tracking as T
from .ports import free_loopback_port

log = logging.getLogger("garment.train")

DONE = "garment_done.json"
STATE = "garment_run.json"


# ---------------------------------------------------------------- the worker


def _ray_context(cfg: TrainConfig):
    import ray.train
    import torch

    from garment_ops.learn.train import Context

    class RayContext(Context):
        def __init__(self, uri: str | None, run_id: str | None):
            c = ray.train.get_context()
            self.rank, self.world = c.get_world_rank(), c.get_world_size()
            self.uri, self.run_id = uri, run_id
            self.pending: dict | None = None
            if cfg.use_gpu:
                import ray.train.torch as rtt

                self.device = str(rtt.get_device())

        def _dist(self):
            import torch.distributed as dist

            return dist if self.world > 1 and dist.is_initialized() else None

        def all_sum(self, values):
            dist = self._dist()
            t = torch.as_tensor(np.asarray(values, np.float64))
            if dist is not None:
                dist.all_reduce(t)
            return t.numpy()

        def all_gather(self, obj):
            dist = self._dist()
            if dist is None:
                return [obj]
            out = [None] * self.world
            dist.all_gather_object(out, obj)
            return out

        def log(self, line: str) -> None:
            # Ray Train patches print() in its workers to log through the root logger and, as
            # Ray has replaced sys.stderr there, also to write it itself: every printed line
            # came twice. Logging it is one console line and one line in Ray Train's app log.
            if self.rank == 0:
                log.info(line)

        def wrap(self, module):
            if self.world > 1:
                from torch.nn.parallel import DistributedDataParallel

                return DistributedDataParallel(module)
            return module

        def report(self, metrics, make_state):
            ckpt = None
            tmp = None
            epoch = int(metrics["epoch"])
            due = epoch % cfg.checkpoint_every == 0 or epoch == cfg.epochs
            if self.rank == 0 and self.uri and self.run_id:
                T.log_metrics(self.uri, self.run_id, {k: v for k, v in metrics.items() if k != "epoch"}, step=epoch)
            if not due:
                # every rank skips the same epochs; a report waits on the controller (~1-2 s
                # here), which dwarfs an epoch on a few dozen drapes
                return
            if self.rank == 0 and make_state is not None:
                tmp = tempfile.mkdtemp(prefix="gckpt")
                torch.save(make_state(), os.path.join(tmp, "state.pt"))
                ckpt = ray.train.Checkpoint.from_directory(tmp)
            ray.train.report({k: float(v) for k, v in metrics.items()}, checkpoint=ckpt)
            if tmp:
                shutil.rmtree(tmp, ignore_errors=True)

    return RayContext


def route_ray_train_logs() -> None:
    """In a Train worker: put Ray Train's per-report line under the ``ray.train`` logger.

    Ray 2.61 logs "Reporting training result N: TrainingReport(...)" (every checkpointed
    epoch, with the whole metrics dict) through ``logging.getLogger(__file__)`` in
    ``ray/train/v2/_internal/execution/context.py``: a logger named by a path, outside
    ``ray.train``, so ``RunConfig(logging_config=LoggingConfig(log_level=...))`` does not
    reach it and it propagates to the worker's root logger and console. Under its module
    name it is handled like "Checkpoint successfully created at ..." (``ray.train`` too):
    on the console and in the app log only at the run's log level, always in Ray Train's
    system log (``<ray session>/logs/train/ray-train-sys-worker-*.log``).
    """
    from ray.train.v2._internal.execution import context as train_context

    current = getattr(train_context, "logger", None)
    if isinstance(current, logging.Logger) and current.name == train_context.__file__:
        train_context.logger = logging.getLogger(train_context.__name__)


def train_loop_per_worker(loop_config: dict) -> None:
    """One Ray Train worker: read this rank's shard, fit (or resume), rank 0 saves the model."""
    import ray.train
    import torch

    from garment_ops.learn.config import from_dict
    from garment_ops.learn.data import read_samples
    from garment_ops.learn.evaluate import save_baselines
    from garment_ops.learn.train import fit, new_model

    route_ray_train_logs()
    cfg = from_dict(loop_config["config"])
    torch.set_num_threads(cfg.threads_per_worker)
    prep = loop_config["prep"]
    ctx = _ray_context(cfg)(loop_config.get("mlflow_uri"), loop_config.get("run_id"))
    resume = None
    ck = ray.train.get_checkpoint()
    if ck is not None:
        with ck.as_directory() as d:
            if (Path(d) / "model" / "model.json").exists():  # the run had finished: report its model again
                if ctx.rank == 0:
                    ctx.log(f"train {prep.garment_type}: finished before; returning its model")
                ray.train.report({"epoch": -1.0, "final": 1.0}, checkpoint=ck if ctx.rank == 0 else None)
                return
            resume = torch.load(Path(d) / "state.pt", map_location="cpu", weights_only=True)
    idx = prep.index
    shard_train = idx.train[ctx.rank::ctx.world]
    shard_val = idx.val[ctx.rank::ctx.world]
    tr = read_samples(idx.url, idx.garment_type, shard_train, storage_options=cfg.storage_options)
    va = read_samples(idx.url, idx.garment_type, shard_val, storage_options=cfg.storage_options)
    ctx.log(f"train {idx.garment_type}: {ctx.world} worker(s); rank 0 reads {len(tr)} training and {len(va)} "
            f"validation drapes of {len(idx.train)} / {len(idx.val)}")
    model = new_model(prep, cfg)
    res = fit(model, tr, va, cfg, ctx, resume)
    final = None
    tmp = None
    if ctx.rank == 0:
        tmp = tempfile.mkdtemp(prefix="gfinal")
        res.model.meta.update(best_epoch=res.best_epoch, epochs_run=res.epochs_run, stopped_early=res.stopped_early,
                              style=res.style)
        res.model.save(Path(tmp) / "model")
        save_baselines(Path(tmp) / "model", res)
        (Path(tmp) / "fit.json").write_text(json.dumps({
            "history": res.history, "best_epoch": res.best_epoch, "epochs_run": res.epochs_run,
            "stopped_early": res.stopped_early, "style": res.style, "seconds": res.seconds, "start": res.start,
            "grad_scales": res.grad_scales}, default=float))
        final = ray.train.Checkpoint.from_directory(tmp)
    ray.train.report({"epoch": float(res.epochs_run), "final": 1.0}, checkpoint=final)
    if tmp:
        shutil.rmtree(tmp, ignore_errors=True)


# ---------------------------------------------------------------- the driver


@dataclass
class TypeReport:
    garment_type: str
    run_folder: str
    resumed: bool
    epochs_run: int = 0
    best_epoch: int = 0
    train_seconds: float = 0.0
    samples_per_s: float = 0.0
    evaluation: dict = field(default_factory=dict)
    mlflow_run_id: str | None = None
    model_uri: str | None = None
    registered: dict = field(default_factory=dict)
    model_dir: str | None = None


@dataclass
class TrainReport:
    store: str
    mlflow_uri: str | None
    types: dict = field(default_factory=dict)
    wall_s: float = 0.0
    type_classifier: dict | None = None
    """What :func:`workflows.type_classifier.train_classifier` returned (None: not trained)."""

    def to_dict(self) -> dict:
        return {"store": self.store, "mlflow_uri": self.mlflow_uri, "wall_s": self.wall_s,
                "types": {t: r.__dict__ for t, r in self.types.items()}, "type_classifier": self.type_classifier}


def _init_ray(address: str | None, workers: int) -> bool:
    import ray

    if ray.is_initialized():
        return False
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    # a worker group that cannot start (CPUs taken) fails instead of retrying forever
    os.environ.setdefault("RAY_TRAIN_WORKER_GROUP_START_TIMEOUT_S", "120")
    addr = address or os.environ.get("RAY_ADDRESS")
    if addr:
        ray.init(address=addr, log_to_driver=True)
        return True
    # Ray Train's placement-group cleaner asks the State API (served by the dashboard) every
    # second whether the controller is alive: without a dashboard each ask logs a warning, and
    # with another Ray on the machine (a second user, parallel tests) its address lookup fails
    # with "Found multiple active Ray instances" and a traceback. So the embedded Ray gets
    # its dashboard on a free loopback port, and the workers are told where it is.
    taken: set[int] = set()  # ports another process bound between our check and Ray's (two retries)
    while True:
        port = free_loopback_port(taken)
        try:
            ray.init(address="local", num_cpus=max(workers, os.cpu_count() or 1), include_dashboard=True,
                     dashboard_host="127.0.0.1", dashboard_port=port, log_to_driver=True,
                     runtime_env={"env_vars": {"RAY_API_SERVER_ADDRESS": f"http://127.0.0.1:{port}"}})
            return True
        except ValueError as exc:
            if "already occupied" not in str(exc) or len(taken) == 2:
                raise
            taken.add(port)
            ray.shutdown()


def _identity_hash(cfg: TrainConfig, ident: dict, garment_type: str) -> str:
    d = cfg.to_dict()
    for k in ("workers", "mlflow_uri", "mlflow_experiment", "register", "storage_path", "eval_simulate",
              "threads_per_worker", "use_gpu", "store", "storage_options"):
        d.pop(k, None)
    blob = json.dumps({"config": d, "data": ident, "type": garment_type}, sort_keys=True, default=str)
    return hashlib.blake2b(blob.encode(), digest_size=5).hexdigest()


def _run_folder(storage: str, base: str, fresh: bool) -> tuple[str, bool]:
    """The Ray Train run name to use: the latest unfinished ``base[.n]`` (resume) or a new one."""
    import fsspec

    fs, root = fsspec.core.url_to_fs(storage)
    n, name = 1, base
    while fs.exists(f"{root}/{name}"):
        if fs.exists(f"{root}/{name}/{DONE}") or fresh:
            n += 1
            name = f"{base}.{n}"
            continue
        return name, True
    return name, False


def _read_json(storage: str, name: str, file: str) -> dict:
    import fsspec

    fs, root = fsspec.core.url_to_fs(storage)
    try:
        with fs.open(f"{root}/{name}/{file}", "r") as f:
            return json.load(f)
    except (FileNotFoundError, OSError, ValueError):
        return {}


def _write_json(storage: str, name: str, file: str, data: dict) -> None:
    import fsspec

    fs, root = fsspec.core.url_to_fs(storage)
    fs.makedirs(f"{root}/{name}", exist_ok=True)
    with fs.open(f"{root}/{name}/{file}", "w") as f:
        json.dump(data, f, default=str)


def storage_path(cfg: TrainConfig) -> str:
    if cfg.storage_path:
        from garment_ops.dataset.store import is_remote

        return cfg.storage_path if is_remote(cfg.storage_path) else str(Path(cfg.storage_path).expanduser().resolve())
    from garment_ops.dataset.store import is_remote

    if is_remote(cfg.store):
        raise GarmentError("a remote store needs storage_path (where Ray Train keeps checkpoints, e.g. s3://bucket/train_runs)")
    return str(T.writable_dir_near(cfg.store) / "train_runs")


def run_train(cfg: TrainConfig, *, address: str | None = None, fresh: bool = False, verbose: bool = False) -> TrainReport:
    """Train, evaluate, log and register every type of ``cfg``.

    The console shows our own progress (one line per epoch shown, with losses and ETA);
    Ray Train's INFO lines (a "Checkpoint successfully created" and a "Reporting training
    result" with the metrics dict per checkpoint, worker-group start) go only to its log
    files in the Ray session (``logs/train/``), unless ``verbose``.
    """
    from ray.train import CheckpointConfig, FailureConfig, LoggingConfig, RunConfig, ScalingConfig
    from ray.train.torch import TorchTrainer

    from garment_ops.dataset.store import normalise_url
    from garment_ops.learn.data import index_store
    from garment_ops.learn.train import prepare_type

    t_all = time.monotonic()
    url = normalise_url(cfg.store)
    cfg = cfg.replace(store=url)
    # every type is checked before anything starts: a bad store or type fails in one line
    indices = {t: index_store(url, t, val_fraction=cfg.val_fraction, seed=cfg.seed, storage_options=cfg.storage_options,
                              max_train=cfg.max_train_samples) for t in cfg.garment_types}
    for t, idx in indices.items():
        if len(idx.train) < 2:
            raise GarmentError(f"{t}: only {len(idx.train)} ok training sample(s) in {url}; a model needs at least 2")
    uri = T.resolve_uri(cfg.mlflow_uri, url)
    storage = storage_path(cfg)
    report = TrainReport(store=url, mlflow_uri=uri)
    exp_id = T.setup(uri, cfg.mlflow_experiment) if uri else None
    started = _init_ray(address, cfg.workers)
    try:
        for t, idx in indices.items():
            report.types[t] = _train_type(cfg, t, idx, prepare_type(idx, cfg), uri, exp_id, storage, fresh,
                                          TorchTrainer, ScalingConfig, RunConfig, FailureConfig, CheckpointConfig,
                                          LoggingConfig(log_level="INFO" if verbose else "WARNING"))
        from .type_classifier import train_classifier

        # beside the model folders too, so that --model DIR (evaluate, serve) finds it
        beside = [Path(r.model_dir).parent for r in report.types.values() if r.model_dir]
        report.type_classifier = train_classifier(url, seed=cfg.seed, storage_options=cfg.storage_options, uri=uri,
                                                  experiment_id=exp_id, register=cfg.register, beside=beside,
                                                  log=lambda line: print(line, file=sys.stderr, flush=True))
    finally:
        if started:
            import ray

            ray.shutdown()
    report.wall_s = time.monotonic() - t_all
    return report


def _train_type(cfg, t, idx, prep, uri, exp_id, storage, fresh, TorchTrainer, ScalingConfig, RunConfig, FailureConfig,
                CheckpointConfig, logging_config) -> TypeReport:
    import mlflow

    from garment_ops.learn.data import read_samples
    from garment_ops.learn.evaluate import evaluate, load_baselines
    from garment_ops.learn.model import GarmentModel

    ident = idx.identity()
    base = f"{cfg.name}-{t}-{_identity_hash(cfg, ident, t)}"
    name, resumed = _run_folder(storage, base, fresh)
    state = _read_json(storage, name, STATE) if resumed else {}
    run_id = state.get("mlflow_run_id") if state.get("mlflow_uri") == uri else None
    if uri:
        if run_id:
            mlflow.start_run(run_id=run_id)
            mlflow.set_tag("resumed", "true")
        else:
            run = mlflow.start_run(experiment_id=exp_id, run_name=f"{cfg.name}-{t}-{time.strftime('%Y%m%d-%H%M%S')}")
            run_id = run.info.run_id
            params = T.flatten(cfg.to_dict())
            params.update({f"data.{k}": str(v) for k, v in ident.items()})
            params["pca.k"] = str(prep.pca.k)
            mlflow.log_params(params)
            mlflow.set_tags({"kind": "shape-space-training", "garment_type": t, "store": idx.url,
                             "store_code_version": str(ident.get("code_version")), "ray_train_run": name,
                             "feature": cfg.model.feature})
            mlflow.log_metrics({"pca_explained_variance": prep.pca.explained, "data.train": len(idx.train),
                                "data.val": len(idx.val), "data.test": len(idx.test)})
        mlflow.end_run()  # rank 0 logs the epochs into it by id; reopened below
    _write_json(storage, name, STATE, {"mlflow_run_id": run_id, "mlflow_uri": uri, "garment_type": t})
    print(f"train {t}: {len(idx.train)} training / {len(idx.val)} validation / {len(idx.test)} test drapes, "
          f"PCA k={prep.pca.k} keeps {100 * prep.pca.explained:.3f} % of the variance; Ray Train run {name} "
          f"{'(resuming)' if resumed else ''} in {storage}", file=sys.stderr, flush=True)

    trainer = TorchTrainer(
        train_loop_per_worker,
        train_loop_config={"config": cfg.to_dict(), "prep": prep, "mlflow_uri": uri, "run_id": run_id},
        scaling_config=ScalingConfig(num_workers=cfg.workers, use_gpu=cfg.use_gpu, resources_per_worker={"CPU": 1}),
        run_config=RunConfig(name=name, storage_path=storage, failure_config=FailureConfig(max_failures=0, controller_failure_limit=0),
                             checkpoint_config=CheckpointConfig(num_to_keep=2), logging_config=logging_config),
    )
    t0 = time.monotonic()
    result = trainer.fit()
    train_s = time.monotonic() - t0
    if result.error is not None:
        raise GarmentError(f"training {t} failed: {str(result.error).splitlines()[0][:300]}")
    rep = TypeReport(t, f"{storage}/{name}", resumed, train_seconds=train_s, mlflow_run_id=run_id)
    out_dir = Path(tempfile.mkdtemp(prefix=f"garment-model-{t}-"))
    with result.checkpoint.as_directory() as d:
        shutil.copytree(Path(d) / "model", out_dir / "model")
        fitinfo = json.loads((Path(d) / "fit.json").read_text())
    model = GarmentModel.load(out_dir / "model")
    rep.epochs_run, rep.best_epoch = int(fitinfo["epochs_run"]), int(fitinfo["best_epoch"])
    history = fitinfo["history"]
    ep_s = [h["seconds"] for h in history]
    rep.samples_per_s = float(len(idx.train) / np.median(ep_s)) if ep_s else 0.0
    test = read_samples(idx.url, t, idx.test, storage_options=cfg.storage_options)
    base_l = load_baselines(out_dir / "model", model)
    rep.evaluation = evaluate(model, test, base_l) if len(test) else {}
    rep.model_dir = str(out_dir / "model")
    if uri:
        _log_results(uri, run_id, model, rep, history, fitinfo, test, base_l, out_dir, cfg)
        print(f"train {t}: logged to MLflow run {run_id}" + (f"; registered {rep.registered['name']} version "
              f"{rep.registered['version']} with alias candidate" if rep.registered.get("version") else ""),
              file=sys.stderr, flush=True)
    _write_json(storage, name, DONE, {"finished_at": time.time(), "registered": rep.registered})
    return rep


def _log_results(uri, run_id, model, rep: TypeReport, history, fitinfo, test, base_l, out_dir: Path, cfg) -> None:
    import mlflow

    from garment_ops.learn import metrics as MX
    from garment_ops.learn.evaluate import predict_from_sketch_inputs
    from garment_ops.learn.plots import review_plots

    T.setup_uri(uri)
    with mlflow.start_run(run_id=run_id):
        flat = {}
        for part in ("sketch", "sketch_augmented", "params"):
            for k, v in rep.evaluation.get(part, {}).items():
                flat[f"test.{part}.{k}"] = v
        for b, rows in rep.evaluation.get("baselines", {}).items():
            for src, row in rows.items():  # "sketch", or "params" (ridge_params)
                for k, v in row.items():
                    flat[f"test.baseline.{b}{'' if src == 'sketch' else '.' + src}.{k}"] = v
        for k, v in (fitinfo.get("start") or {}).items():
            flat[f"start.{k}"] = v  # the closed-form start's validation terms
        for k, v in (fitinfo.get("grad_scales") or {}).items():
            flat[f"grad_scale.{k}"] = v
        flat.update({"train_seconds": rep.train_seconds, "epochs_run": rep.epochs_run, "best_epoch": rep.best_epoch,
                     "train_samples_per_s": rep.samples_per_s, **{k: v for k, v in fitinfo.get("style", {}).items()}})
        mlflow.log_metrics({k: float(v) for k, v in flat.items() if v is not None and np.isfinite(float(v))})
        mlflow.log_dict(rep.evaluation, "evaluation.json")
        mlflow.log_dict({"history": history}, "history.json")
        if len(test):
            errors = {"joint model": 1000 * MX.vertex_error(model.m_to_verts(predict_from_sketch_inputs(
                model, model.sketch_inputs(test.sketches[:, 0]))[1]), test.verts)}
            if base_l is not None:
                from garment_ops.learn.train import hog_distance_matrix

                hog = model.sketch_inputs(test.sketches[:, 0]) if model.config.feature == "hog" else None
                if hog is None:
                    from garment_ops.learn.model import hog_features

                    hog = hog_features(test.sketches[:, 0])
                nn = hog_distance_matrix(hog, base_l.bank_hog).argmin(1)
                errors["nearest neighbour"] = 1000 * MX.vertex_error(model.m_to_verts(base_l.bank_m[nn]), test.verts)
            plots = review_plots(model, history, test, errors, out_dir / "plots")
            for p in plots:
                mlflow.log_artifact(str(p), "plots")
        info = T.log_model(out_dir / "model", model, cfg.register)
        rep.model_uri = info["model_uri"]
        rep.registered = {"name": info["name"], "version": info["version"]}
        if info["version"]:
            from mlflow.tracking import MlflowClient

            MlflowClient().set_model_version_tag(info["name"], info["version"], "test_sketch_mesh_vert_pct",
                                                 str(rep.evaluation.get("sketch", {}).get("mesh_vert_pct")))
            mlflow.set_tag("registered_version", info["version"])


# ---------------------------------------------------------------- command line


def add_train_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", required=True, metavar="FILE", help="train config (YAML or JSON; see configs/train/)")
    p.add_argument("--store", metavar="URL", help="override the config's dataset store")
    p.add_argument("--mlflow-uri", metavar="URI", help="override the config's MLflow tracking URI ('off' disables)")
    p.add_argument("--workers", type=int, metavar="N", help="Ray Train workers (DDP)")
    p.add_argument("--epochs", type=int, metavar="N", help="override the maximum number of epochs")
    p.add_argument("--types", metavar="T,..", help="override garment_types (comma-separated)")
    p.add_argument("--address", metavar="ADDR", help="Ray cluster address (default: RAY_ADDRESS, else a local Ray)")
    p.add_argument("--fresh", action="store_true", help="start a new run instead of resuming an unfinished one")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--verbose", action="store_true",
                   help="also show Ray Train's own lines on the console (one per checkpoint and per report, with the "
                   "metrics); without it they are only in Ray's session logs, logs/train/ray-train-*.log")


def train_from_args(args: argparse.Namespace) -> int:
    from garment_ops.learn.evaluate import format_table

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    cfg = load_config(args.config, store=args.store, mlflow_uri=args.mlflow_uri, workers=args.workers, epochs=args.epochs,
                      garment_types=args.types)
    report = run_train(cfg, address=args.address, fresh=args.fresh, verbose=args.verbose)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2, default=float))
        return 0
    print(f"training finished in {report.wall_s:.0f} s")
    for t, r in report.types.items():
        print(f"{t}: {r.epochs_run} epochs (best {r.best_epoch}), {r.train_seconds:.0f} s on Ray Train, "
              f"{r.samples_per_s:.0f} training samples/s" + (", resumed" if r.resumed else ""))
    print(format_table({t: r.evaluation for t, r in report.types.items()}))
    tc = report.type_classifier
    if tc and tc.get("test", {}).get("n"):
        print(f"type classifier: {100 * tc['test']['accuracy']:.1f} % of {tc['test']['n']} test sketches "
              f"({', '.join(tc['classes'])})")
    if report.mlflow_uri:
        print(f"MLflow: mlflow ui --backend-store-uri {report.mlflow_uri} --host 127.0.0.1")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m workflows.train", description=__doc__.split("\n\n")[0])
    add_train_args(p)
    args = p.parse_args(argv)
    try:
        return train_from_args(args)
    except GarmentError as exc:
        print(f"train: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("train: interrupted; run the same command again to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
