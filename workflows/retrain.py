"""Scheduled retraining: ``python -m workflows.retrain --config FILE [--grow N --build-config FILE]``.

One job: optionally grow the store by N fresh samples per type (the dataset build), train
(new versions get the alias ``candidate``), evaluate on the test split, and move the
alias ``production`` to the new version of a type only when its test error (sketch ->
mesh vertices, ``mesh_vert_pct``) is lower than the current production version's on the
same test samples. Either way the decision and both figures are recorded as tags on the
versions involved. Rollback is moving the alias back:
``python -m workflows.retrain --mlflow-uri URI --promote skirt=3``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from garment_ops.errors import GarmentError

from . import tracking as T

METRIC = "mesh_vert_pct"


def set_production(uri: str, garment_type: str, version: str, reason: str) -> str | None:
    """Point ``garment-<type>@production`` at ``version``; returns the version it left.
    Tags record where the alias came from (MLflow keeps no alias history)."""
    from mlflow.tracking import MlflowClient

    client = MlflowClient(uri, registry_uri=uri)
    name = T.registered_name(garment_type)
    try:
        client.get_model_version(name, str(version))
    except Exception:  # noqa: BLE001
        raise GarmentError(f"{name} has no version {version}") from None
    try:
        old = str(client.get_model_version_by_alias(name, "production").version)
    except Exception:  # noqa: BLE001 - no production yet
        old = None
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
    client.set_registered_model_alias(name, "production", str(version))
    client.set_model_version_tag(name, str(version), "production_since", stamp)
    client.set_model_version_tag(name, str(version), "production_reason", reason[:4000])
    if old is not None and old != str(version):
        client.set_model_version_tag(name, str(version), "replaced_version", old)
        client.set_model_version_tag(name, old, "production_until", stamp)
        client.set_model_version_tag(name, old, "replaced_by", str(version))
    return old


def decide(candidate_err: float, production_err: float | None) -> tuple[bool, str]:
    """Promote only a strictly better candidate (lower test error); the reason in words."""
    if production_err is None:
        return True, f"no production version yet (candidate test {METRIC} {candidate_err:.3f} %)"
    if candidate_err < production_err:
        return True, f"test {METRIC} {candidate_err:.3f} % < production's {production_err:.3f} %"
    return False, f"test {METRIC} {candidate_err:.3f} % is not below production's {production_err:.3f} %"


def run_retrain(cfg, *, grow: int = 0, build_config: str | None = None, address: str | None = None, log=print) -> dict:
    """Grow (optional), train, evaluate and promote; returns {type: decision record}."""
    from mlflow.tracking import MlflowClient

    from garment_ops.dataset.store import normalise_url
    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.learn.evaluate import evaluate, load_baselines
    from garment_ops.learn.model import GarmentModel

    from .train import run_train

    url = normalise_url(cfg.store)
    cfg = cfg.replace(store=url, register=True)
    uri = T.resolve_uri(cfg.mlflow_uri, url)
    if uri is None:
        raise GarmentError("retraining needs an MLflow registry (mlflow_uri is off)")
    if grow:
        if not build_config:
            raise GarmentError("--grow needs --build-config (the config the store was built with)")
        from garment_ops.dataset import store as S
        from garment_ops.dataset.config import load_config as load_build

        from .build_dataset import run_build

        root = S.open_root(url, "r", cfg.storage_options)
        have = int(S.check_root(root).get("config", {}).get("samples_per_type", 0))
        bcfg = load_build(build_config, store=url, samples_per_type=have + int(grow))
        log(f"retrain: growing {url} from {have} to {have + int(grow)} samples per type")
        rep = run_build(bcfg, address=address)
        if rep.status != "finished":
            raise GarmentError("the dataset build was interrupted: nothing was trained")
    report = run_train(cfg, address=address)
    T.setup_uri(uri)
    client = MlflowClient(uri, registry_uri=uri)
    out = {}
    for t, r in report.types.items():
        version = r.registered.get("version")
        if not version:
            raise GarmentError(f"{t}: the new model was not registered")
        cand = r.evaluation.get("sketch", {}).get(METRIC)
        if cand is None:
            raise GarmentError(f"{t}: the store's test split is empty, so the candidate cannot be judged")
        prod_err, prod_version = None, None
        try:
            prod_version = str(client.get_model_version_by_alias(T.registered_name(t), "production").version)
        except Exception:  # noqa: BLE001 - none yet
            prod_version = None
        if prod_version is not None and prod_version != str(version):
            d, _ = T.download_model(uri, t, version=prod_version)
            pm = GarmentModel.load(d)
            idx = index_store(url, t, val_fraction=cfg.val_fraction, seed=cfg.seed, storage_options=cfg.storage_options)
            test = read_samples(url, t, idx.test, storage_options=cfg.storage_options)
            prod_err = evaluate(pm, test, load_baselines(d, pm))["sketch"][METRIC]
        promote, why = decide(float(cand), prod_err)
        name = T.registered_name(t)
        client.set_model_version_tag(name, str(version), "retrain_decision", ("promoted: " if promote else "kept out: ") + why)
        client.set_model_version_tag(name, str(version), f"test_{METRIC}", f"{cand:.4f}")
        if prod_version is not None and prod_err is not None:
            client.set_model_version_tag(name, prod_version, f"retest_{METRIC}_{time.strftime('%Y%m%d-%H%M%S')}", f"{prod_err:.4f}")
        if promote:
            set_production(uri, t, str(version), why)
        log(f"retrain {t}: version {version} {'promoted to production' if promote else 'not promoted'}: {why}")
        out[t] = {"version": str(version), "promoted": promote, "reason": why, "candidate_error": cand,
                  "production_error": prod_err, "previous_production": prod_version}
    tc = report.type_classifier or {}
    if tc.get("registered", {}).get("version"):
        out["type-classifier"] = promote_classifier(uri, tc, url, cfg.storage_options, log)
    return out


def promote_classifier(uri: str, trained: dict, url: str, storage_options, log=print) -> dict:
    """Move ``garment-type-classifier@production`` to the new version unless the current
    one is more accurate on the same test sketches (the models' rule, on accuracy)."""
    from .evaluate import evaluate_classifier
    from .type_classifier import KEY, NAME, load_version, registered_version

    version = trained["registered"]["version"]
    cand = (trained.get("test") or {}).get("accuracy")
    prod_version = registered_version(uri, "production")
    prod_acc = None
    unreadable = None
    if prod_version is not None and prod_version != version and cand is not None:
        try:
            prod_acc = evaluate_classifier(url, (load_version(uri, prod_version), prod_version, ""), "test",
                                           storage_options)["accuracy"]
        except GarmentError as exc:  # e.g. production learned from sketches of another framing
            unreadable = str(exc).splitlines()[0][:300]
    if prod_acc is None:
        promote, why = True, ("no production type classifier yet" if prod_version is None
                              else f"production cannot be judged on these sketches: {unreadable}" if unreadable
                              else "no test sketches to compare on")
    else:
        promote = cand >= prod_acc
        why = f"test accuracy {100 * cand:.2f} % {'>=' if promote else '<'} production's {100 * prod_acc:.2f} %"
    if promote:
        set_production(uri, KEY, version, why)
    log(f"retrain {NAME}: version {version} {'promoted to production' if promote else 'not promoted'}: {why}")
    return {"version": version, "promoted": promote, "reason": why, "candidate_accuracy": cand,
            "production_accuracy": prod_acc, "previous_production": prod_version}


def main(argv=None) -> int:
    from garment_ops.learn.config import load_config

    p = argparse.ArgumentParser(prog="python -m workflows.retrain", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", metavar="FILE", help="train config (YAML or JSON)")
    p.add_argument("--store", metavar="URL")
    p.add_argument("--mlflow-uri", metavar="URI")
    p.add_argument("--workers", type=int, metavar="N")
    p.add_argument("--epochs", type=int, metavar="N")
    p.add_argument("--types", metavar="T,..")
    p.add_argument("--grow", type=int, default=0, metavar="N", help="first add N fresh samples per type to the store")
    p.add_argument("--build-config", metavar="FILE", help="the store's build config (for --grow)")
    p.add_argument("--address", metavar="ADDR")
    p.add_argument("--promote", metavar="TYPE=VERSION", help="only move production to VERSION (a rollback)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    try:
        if args.promote:
            if not args.mlflow_uri:
                raise GarmentError("--promote needs --mlflow-uri")
            t, _, v = args.promote.partition("=")
            if not v:
                raise GarmentError("--promote takes TYPE=VERSION, e.g. skirt=3")
            old = set_production(T.resolve_uri(args.mlflow_uri, "."), t.strip(), v.strip(), "set by hand (rollback)")
            print(f"{T.registered_name(t.strip())}@production: version {v.strip()} (was {old})")
            return 0
        if not args.config:
            raise GarmentError("--config is required (or --promote TYPE=VERSION)")
        if args.grow < 0:
            raise GarmentError("--grow must be >= 0")
        cfg = load_config(args.config, store=args.store, mlflow_uri=args.mlflow_uri, workers=args.workers,
                          epochs=args.epochs, garment_types=args.types)
        res = run_retrain(cfg, grow=args.grow, build_config=args.build_config, address=args.address)
        print(json.dumps(res, indent=2, default=float) if args.json else
              "\n".join(f"{t}: version {r['version']} {'PROMOTED' if r['promoted'] else 'kept out'} ({r['reason']})"
                        for t, r in res.items()))
        return 0
    except GarmentError as exc:
        print(f"retrain: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("retrain: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
