"""Evaluate trained shape-space models on a store: ``python -m workflows.evaluate``.

The paper's Table 1 for each garment type (from a sketch and from parameters, with the
nearest-neighbour and direct S -> M baselines), on any store of the same type and
resolution; optionally a simulation check (``--simulate N``: drape N inferred designs
with Newton and compare). Models come from the MLflow registry (``--alias``) or a
model folder written by training (``--model DIR``). Where a type classifier comes with
them (``garment-type-classifier`` of the same alias, or ``DIR/type_classifier``), its
accuracy on the same split of every type of the store is the top-level key
``type_classifier``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from garment_ops.errors import GarmentError

from . import tracking as T


def load_models(*, mlflow_uri: str | None = None, alias: str | None = None, model_dir: str | None = None,
                types: list[str] | None = None) -> dict:
    """{type: (GarmentModel, Baselines or None, source)} from a folder or the registry."""
    from garment_ops.learn.evaluate import load_baselines
    from garment_ops.learn.model import GarmentModel

    out = {}
    if model_dir:
        d = Path(model_dir)
        dirs = [d] if (d / "model.json").exists() else sorted(p.parent for p in d.glob("*/model.json"))
        if not dirs:
            raise GarmentError(f"no model in {d} (expected model.json, or <type>/model.json folders)")
        for p in dirs:
            m = GarmentModel.load(p)
            if types and m.garment_type not in types:
                continue
            out[m.garment_type] = (m, load_baselines(p, m), str(p))
        return out
    if not mlflow_uri:
        raise GarmentError("give --model DIR, or --mlflow-uri URI with --alias NAME")
    alias = alias or "production"
    T.setup_uri(mlflow_uri)
    wanted = types or T.registered_types(mlflow_uri, alias)
    if not wanted:
        raise GarmentError(f"no registered garment model has the alias {alias!r} in {mlflow_uri}")
    for t in wanted:
        d, version = T.download_model(mlflow_uri, t, alias)
        m = GarmentModel.load(d)
        out[t] = (m, load_baselines(d, m), f"{T.registered_name(t)} version {version} (@{alias})")
    return out


def run_evaluate(store: str, models: dict, split: str = "test", simulate: int = 0,
                 storage_options: dict | None = None, log=print) -> dict:
    """{type: Table 1 dict (plus "source" and, with ``simulate``, "simulation")}."""
    from garment_ops.dataset.store import normalise_url
    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.learn.evaluate import evaluate

    url = normalise_url(store)
    results = {}
    for t, (model, baselines, source) in models.items():
        seed = int(model.meta.get("train_config", {}).get("seed", 0))
        vf = float(model.meta.get("train_config", {}).get("val_fraction", 0.1))
        idx = index_store(url, t, val_fraction=vf, seed=seed, storage_options=storage_options)
        rows = idx.part("train+val" if split == "train" else split)
        if len(rows) == 0:
            raise GarmentError(f"the {split} split of {t} in {url} has no ok samples")
        s = read_samples(url, t, rows, storage_options=storage_options)
        r = evaluate(model, s, baselines)
        r["source"] = source
        if simulate:
            from .simulate import simulate_predictions

            r["simulation"] = simulate_predictions(model, s, simulate, idx.attrs.get("resolution", "coarse"), log=log)
        results[t] = r
    return results


def evaluate_classifier(store: str, loaded, split: str = "test", storage_options: dict | None = None) -> dict:
    """{accuracy, n, accuracy_augmented, n_augmented, confusion, classes, source} of a loaded
    type classifier ((clf, version, source) of :func:`workflows.type_classifier.load`) on
    ``split`` of every type of the store (train: the whole train split)."""
    from garment_ops.dataset.store import normalise_url
    from garment_ops.learn.classify import accuracy_report, read_training_sketches

    clf, version, source = loaded
    url = normalise_url(store)
    sketches, ident = read_training_sketches(url, part="train+val" if split == "train" else split,
                                             storage_options=storage_options)
    if not sketches:
        raise GarmentError(f"the {split} split of {url} has no ok samples for the type classifier")
    return {**accuracy_report(clf, sketches, ident), "version": version, "source": source}


def format_classifier(r: dict) -> str:
    """One line: accuracy, counts and the confusions."""
    wrong = [f"{t}->{p} {n}" for t, row in r["confusion"].items() for p, n in row.items() if p != t and n]
    aug = (f", augmented {100 * r['accuracy_augmented']:.1f} % of {r['n_augmented']}"
           if r.get("accuracy_augmented") is not None else "")
    return (f"type classifier ({r['source']}): {100 * r['accuracy']:.1f} % of {r['n']} sketches{aug}; "
            f"confused: {', '.join(wrong) or 'none'}")


def add_eval_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--store", required=True, metavar="URL", help="a dataset store of the same types and resolution")
    p.add_argument("--mlflow-uri", metavar="URI", help="the MLflow registry to take models from")
    p.add_argument("--alias", metavar="NAME", help="registered model alias (default: production)")
    p.add_argument("--model", metavar="DIR", help="a model folder (model.json) or a folder of <type>/ model folders")
    p.add_argument("--split", choices=("test", "train", "all"), default="test", help="which samples (default: test)")
    p.add_argument("--types", metavar="T,..", help="only these garment types")
    p.add_argument("--simulate", type=int, default=0, metavar="N",
                   help="also drape N inferred designs per type with Newton and compare (slow: seconds each)")
    p.add_argument("--json", action="store_true", help="print JSON")


def evaluate_from_args(args: argparse.Namespace) -> int:
    from garment_ops.learn.evaluate import dumps, format_table

    if args.model and args.mlflow_uri:
        raise GarmentError("give either --model DIR or --mlflow-uri URI (with --alias), not both")
    if args.simulate < 0:
        raise GarmentError("--simulate must be >= 0")
    types = [t.strip() for t in args.types.split(",")] if args.types else None
    uri = T.resolve_uri(args.mlflow_uri, args.store) if args.mlflow_uri else None
    models = load_models(mlflow_uri=uri, alias=args.alias, model_dir=args.model, types=types)
    quiet = (lambda *_: None) if args.json else (lambda line: print(line, file=sys.stderr, flush=True))
    res = run_evaluate(args.store, models, args.split, args.simulate, log=quiet)
    from .type_classifier import load as load_classifier

    clf = load_classifier(mlflow_uri=uri, alias=args.alias, model_dir=args.model)
    if clf is not None:
        res["type_classifier"] = evaluate_classifier(args.store, clf, args.split)
    if args.json:
        print(dumps(res))
        return 0
    print(format_table(res, args.split))
    for t, r in res.items():
        if t == "type_classifier":
            continue
        print(f"{t}: model {r['source']}; PCA reconstruction floor {r['pca_reconstruction_mm']:.1f} mm")
        sim = r.get("simulation")
        if sim:
            print(f"{t}: simulated {sim['n']} inferred designs ({sim['ok']} ok): predicted mesh "
                  f"{_mm(sim['mean_pred_vs_sim_mm'])} from its own drape, that drape {_mm(sim['mean_sim_vs_truth_mm'])} "
                  f"from the sample's drape")
    if "type_classifier" in res:
        print(format_classifier(res["type_classifier"]))
    return 0


def _mm(v) -> str:
    return "n/a" if v is None else f"{v:.1f} mm"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m workflows.evaluate", description=__doc__.split("\n\n")[0])
    add_eval_args(p)
    args = p.parse_args(argv)
    try:
        return evaluate_from_args(args)
    except GarmentError as exc:
        print(f"evaluate: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
