"""The main job on one machine, end to end: build (or continue) a dataset, train the shared
shape space on it, register and promote the models, and serve the designers' UI.

    garment studio [--config configs/studio.yaml] [--train-config configs/train/studio.yaml] [--port 8000]

Each step is the command a user would run by hand (``garment dataset build``, ``garment
train``, ``garment retrain --promote``, ``garment serve``), in order, on the embedded default
(a local Ray, the MLflow store beside the dataset). Running it again simulates nothing twice
and trains only when a type has no production model yet (``--retrain`` trains again).
"""

import argparse
import json
import signal
import sys
import time
from pathlib import Path

from garment_ops.errors import GarmentError

REPO = Path(__file__).resolve().parents[1]


def add_studio_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(REPO / "configs" / "studio.yaml"), help="dataset build config")
    p.add_argument("--train-config", default=str(REPO / "configs" / "train" / "studio.yaml"), help="training config")
    p.add_argument("--store", help="the dataset store (default: the build config's)")
    p.add_argument("--mlflow-uri", help="MLflow store (default: sqlite beside the dataset)")
    p.add_argument("--retrain", action="store_true", help="train even where a production model exists")
    p.add_argument("--no-serve", action="store_true", help="stop after training and promotion")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--workers", type=int, help="CPUs for the build (default: all)")
    p.add_argument("--verbose", action="store_true",
                   help="also show Ray Train's own per-checkpoint and per-report lines (as garment train --verbose)")


def _production(uri: str, types) -> dict:
    from mlflow.tracking import MlflowClient

    from workflows import tracking as T

    client = MlflowClient(uri, registry_uri=uri)
    out = {}
    for t in types:
        try:
            out[t] = str(client.get_model_version_by_alias(T.registered_name(t), "production").version)
        except Exception:  # noqa: BLE001 - none yet
            continue
    return out


def _promote_classifier(uri: str, tc: dict | None, store: str) -> None:
    """The type classifier trained with the models goes to production with them."""
    from workflows.retrain import set_production
    from workflows.type_classifier import KEY, NAME

    version = ((tc or {}).get("registered") or {}).get("version")
    if not version:
        return
    set_production(uri, KEY, version, "garment studio: trained on " + store)
    acc = (tc.get("test") or {}).get("accuracy")
    print(f"  {NAME} version {version} -> production"
          + (f" (test accuracy {100 * acc:.1f} %)" if acc is not None else ""), flush=True)


def studio_from_args(args: argparse.Namespace, *, end_process: bool = False) -> int:
    """The four steps; ``end_process``: as :func:`~workflows.serve.cli.serve_from_args`'s, once the service stopped."""
    from garment_ops.dataset.config import load_config as load_build
    from garment_ops.learn.config import load_config as load_train
    from workflows import tracking as T
    from workflows.build_dataset import format_summary, resolve_mlflow_uri, run_build
    from workflows.retrain import set_production
    from workflows.serve import serve_from_args
    from workflows.train import run_train

    t0 = time.monotonic()
    build = load_build(args.config, store=args.store, mlflow_uri=args.mlflow_uri, workers=args.workers)
    print(f"studio 1/4: dataset {build.store} ({build.samples_per_type} per type of {', '.join(build.garment_types)})",
          flush=True)
    rep = run_build(build)
    print(f"build {rep.status}: {rep.ok} ok, {rep.failed} failed this run in {rep.wall_s:.0f} s", flush=True)
    print(format_summary(rep.summary), flush=True)
    if rep.status != "finished":
        print("studio: the build was interrupted; run the same command again to continue", file=sys.stderr)
        return 130
    store = rep.store
    uri = resolve_mlflow_uri(build, store) or T.resolve_uri(None, store)
    train = load_train(args.train_config, store=store, mlflow_uri=uri, garment_types=None)
    prod = _production(uri, train.garment_types)
    todo = [t for t in train.garment_types if args.retrain or t not in prod]
    if todo:
        print(f"studio 2/4: training {', '.join(todo)} on Ray Train (MLflow {uri})", flush=True)
        before = signal.getsignal(signal.SIGINT)
        try:
            tr = run_train(train.replace(garment_types=tuple(todo)), verbose=args.verbose)
        finally:  # Ray Train leaves its own Ctrl-C handler behind (it aborts a controller that is gone)
            signal.signal(signal.SIGINT, before)
        print("studio 3/4: promoting the new models to production", flush=True)
        for t, r in tr.types.items():
            reg = r.registered or {}
            if reg.get("version"):
                set_production(uri, t, reg["version"], "garment studio: trained on " + store)
                ev = (r.evaluation or {}).get("sketch", {})
                err = ev.get("mesh_vert_pct")
                print(f"  {t}: garment-{t} version {reg['version']} -> production"
                      + (f" (test sketch->mesh {err:.2f} %)" if isinstance(err, (int, float)) else ""), flush=True)
        _promote_classifier(uri, tr.type_classifier, store)
    else:
        print(f"studio 2/4, 3/4: production models exist ({json.dumps(prod)}); --retrain trains again", flush=True)
        from workflows.type_classifier import registered_version, train_classifier

        if registered_version(uri, "production") is None:  # a registry from before the classifier: seconds
            exp_id = T.setup(uri, train.mlflow_experiment)
            _promote_classifier(uri, train_classifier(store, seed=train.seed, storage_options=train.storage_options,
                                                      uri=uri, experiment_id=exp_id,
                                                      log=lambda line: print(line, flush=True)), store)
    print(f"studio: data and models ready in {time.monotonic() - t0:.0f} s; MLflow UI: "
          f"mlflow ui --backend-store-uri {uri} --host 127.0.0.1", flush=True)
    if args.no_serve:
        return 0
    print("studio 4/4: serving the designers' UI", flush=True)
    serve_args = argparse.Namespace(mlflow_uri=uri, alias="production", model_dir=None, types=None, host=args.host,
                                    port=args.port, replicas="1", reload_interval=30.0, address=None, num_cpus=None)
    return serve_from_args(serve_args, end_process=end_process)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m workflows.studio", description=__doc__.split("\n\n")[0])
    add_studio_args(p)
    try:
        return studio_from_args(p.parse_args(argv), end_process=True)
    except GarmentError as exc:
        print(f"studio: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
