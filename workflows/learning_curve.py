"""Test error against the number of training drapes: ``python -m workflows.learning_curve``.

    python -m workflows.learning_curve --config FILE [--fractions 0.25,0.5,1] [--eval-store URL]
        [--types T,..] [--mlflow-uri URI] [--json]

For each type and fraction f, trains the model of ``--config`` on the first f of the
training part (a seeded order) in this process (one CPU thread; the same pure loop a
Ray Train worker runs) and evaluates it on the test split (and, with ``--eval-store``,
on every ok sample of another store of the same resolution), so the figures can be
extrapolated to a larger dataset. Logs one MLflow run with the table and a plot."""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from garment_ops.errors import GarmentError

from . import tracking as T

KEYS = ("mesh_vert_pct", "mesh_vert_mm", "garment_params_pct")


def run_curve(cfg, fractions: list[float], eval_store: str | None = None, log=print) -> dict:
    import numpy as np
    import torch

    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.learn.evaluate import Baselines, evaluate
    from garment_ops.learn.train import train_local

    torch.set_num_threads(cfg.threads_per_worker)
    out: dict = {}
    for t in cfg.garment_types:
        full = index_store(cfg.store, t, val_fraction=cfg.val_fraction, seed=cfg.seed)
        test = read_samples(cfg.store, t, full.test)
        extra = None
        if eval_store:
            ei = index_store(eval_store, t)
            extra = read_samples(eval_store, t, ei.part("all"))
        rows = []
        for f in fractions:
            n = max(2, int(round(f * len(full.train))))
            idx = index_store(cfg.store, t, val_fraction=cfg.val_fraction, seed=cfg.seed, max_train=n)
            res, _ = train_local(idx, cfg.replace(max_train_samples=n, style_epochs=0))
            b = Baselines(res.bank["hog"].astype(np.float32), res.bank["p_unit"], res.bank["m"], res.baseline)
            row = {"fraction": f, "train_samples": n, "epochs": res.epochs_run}
            for name, s in (("test", test), ("eval_store", extra)):
                if s is None or len(s) == 0:
                    continue
                r = evaluate(res.model, s, b)
                row[name] = {"n": r["n"], "sketch": {k: r["sketch"][k] for k in KEYS},
                             "params": {k: r["params"][k] for k in KEYS},
                             "nearest_neighbour": {k: r["baselines"]["nearest_neighbour"]["sketch"][k] for k in KEYS},
                             "direct_s2m": {k: r["baselines"]["direct_s2m"]["sketch"][k] for k in KEYS[:2]}
                             if "direct_s2m" in r.get("baselines", {}) else {}}
            rows.append(row)
            log(f"learning curve {t}: {n} training drapes -> test sketch->mesh {row['test']['sketch']['mesh_vert_pct']:.2f} %"
                + (f", other store {row['eval_store']['sketch']['mesh_vert_pct']:.2f} %" if "eval_store" in row else ""))
        out[t] = rows
    return out


def plot_curve(curve: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(curve), figsize=(4.5 * len(curve), 3.8), dpi=110, squeeze=False)
    for ax, (t, rows) in zip(axes[0], curve.items()):
        n = [r["train_samples"] for r in rows]
        for part, style in (("test", "-"), ("eval_store", ":")):
            if part not in rows[0]:
                continue
            for method, key, c in (("sketch", "joint, sketch", "C0"), ("params", "joint, params", "C2"),
                                   ("nearest_neighbour", "nearest neighbour", "C1"), ("direct_s2m", "direct S->M", "C7")):
                ys = [r[part][method].get("mesh_vert_pct") for r in rows]
                if all(y is not None for y in ys):
                    ax.plot(n, ys, style, color=c, marker="o", label=f"{key} ({part})")
        ax.set_xscale("log")
        ax.set_xlabel("training drapes")
        ax.set_ylabel("mesh vertex error (%)")
        ax.set_title(t)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    from garment_ops.learn.config import load_config

    p = argparse.ArgumentParser(prog="python -m workflows.learning_curve", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", required=True, metavar="FILE")
    p.add_argument("--store", metavar="URL")
    p.add_argument("--fractions", default="0.25,0.5,1", metavar="F,..")
    p.add_argument("--eval-store", metavar="URL", help="also evaluate on every ok sample of this store")
    p.add_argument("--types", metavar="T,..")
    p.add_argument("--mlflow-uri", metavar="URI")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    try:
        fr = [float(x) for x in args.fractions.split(",")]
        if not fr or any(not 0 < f <= 1 for f in fr):
            raise GarmentError("--fractions are numbers in (0, 1], e.g. 0.25,0.5,1")
        cfg = load_config(args.config, store=args.store, garment_types=args.types, mlflow_uri=args.mlflow_uri)
        quiet = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731
        curve = run_curve(cfg, fr, args.eval_store, log=quiet)
        uri = T.resolve_uri(cfg.mlflow_uri, cfg.store)
        if uri:
            import mlflow

            exp = T.setup(uri, cfg.mlflow_experiment)
            with mlflow.start_run(experiment_id=exp, run_name=f"{cfg.name}-learning-curve"), tempfile.TemporaryDirectory() as d:
                mlflow.set_tags({"kind": "learning-curve", "store": cfg.store})
                mlflow.log_dict(curve, "learning_curve.json")
                mlflow.log_artifact(str(plot_curve(curve, Path(d) / "learning_curve.png")))
        if args.json:
            print(json.dumps(curve, indent=2, default=float))
        else:
            for t, rows in curve.items():
                print(f"{t}: " + "; ".join(f"{r['train_samples']} drapes: test {r['test']['sketch']['mesh_vert_pct']:.2f} %"
                                           for r in rows))
        return 0
    except GarmentError as exc:
        print(f"learning_curve: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
