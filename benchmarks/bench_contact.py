"""Predicted drapes that pass through the body, before and after resolving them
(:mod:`garment_ops.learn.contact`), and what resolving costs per query.

    python benchmarks/bench_contact.py --store /work/data/train-v1-body.zarr --split all \\
        --mlflow-uri sqlite:////work/exp/mlflow/mlflow.db --alias candidate [--types T,..] [--json]
    python benchmarks/bench_contact.py --store STORE --model DIR ...

For each type, on the samples of ``--split``: the drapes predicted from the true
parameters (on the true body) and from the clean sketches (on the predicted body, as the
service shows them). Penetration: the mean and worst share of vertices more than 2 mm
inside the full-resolution body (the simulator's quality figure), before and after; the
share of vertices moved; the p99 / largest relative change of edges of 1 cm or more; the
largest move of a vertex more than 5 cm from the body. Cost, one query at a time on one
core (BLAS threads pinned to 1): ``resolve`` with the body's collision surface cached (what
a repeated body costs the service), ``body`` building that surface for a new body
(make_body + collision proxy + BVH), and the model's own ``from_params`` for scale; CPU and
wall ms, median and p95 over samples x ``--repeats``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

import numpy as np  # noqa: E402


def stats(cpu: list, wall: list) -> dict:
    c, w = 1000.0 * np.asarray(cpu), 1000.0 * np.asarray(wall)
    return {"cpu_ms_median": float(np.median(c)), "cpu_ms_p95": float(np.percentile(c, 95)),
            "wall_ms_median": float(np.median(w)), "wall_ms_p95": float(np.percentile(w, 95))}


def clock(f, *a):
    c, w = time.process_time(), time.perf_counter()
    out = f(*a)
    return out, time.process_time() - c, time.perf_counter() - w


def shape_row(model, before: np.ndarray, after: np.ndarray, betas: np.ndarray) -> dict:
    """Edge-length change (edges >= 1 cm) and the largest move of far vertices (> 5 cm)."""
    from garment_ops.drape.quality import mesh_edges
    from garment_ops.learn.contact import body_surface

    e = mesh_edges(model.template.faces)
    change, far = [], 0.0
    for p, a, b in zip(before, after, betas):
        l0 = np.linalg.norm(p[e[:, 0]] - p[e[:, 1]], axis=1)
        l1 = np.linalg.norm(a[e[:, 0]] - a[e[:, 1]], axis=1)
        change.append(np.abs(l1 / l0 - 1.0)[l0 > 0.01])
        sd = body_surface(b).query(p, max_dist=1.0)[0]
        mv = np.linalg.norm(a - p, axis=1)[sd > 0.05]
        far = max(far, float(mv.max(initial=0.0)))
    ch = np.concatenate(change)
    return {"edge_change_p99": float(np.percentile(ch, 99)), "edge_change_max": float(ch.max()),
            "far_move_max_mm": 1000.0 * far}


def bench_type(model, s, repeats: int) -> dict:
    from garment_ops.learn import contact as C
    from garment_ops.learn.evaluate import contact_row, predict_from_params, predict_from_sketch_inputs

    p_par, m_par = predict_from_params(model, s)
    p_sk, m_sk = predict_from_sketch_inputs(model, model.sketch_inputs(s.sketches[:, 0]))
    sources = {"params": (model.m_to_verts(m_par), s.betas),
               "sketch": (model.m_to_verts(m_sk), model.space.denormalise(p_sk)[2])}
    out = {"n": int(len(s)), "vertices": int(model.pca.mean.size // 3)}
    for name, (verts, betas) in sources.items():
        row = contact_row(model, verts, betas)
        after, _ = model.resolve_contact(verts, betas)
        out[name] = {**row, **shape_row(model, verts, after, betas)}
    verts, betas = sources["params"]
    faces = model.template.faces
    t = {"resolve": ([], []), "body": ([], []), "from_params": ([], [])}
    for _ in range(repeats):
        for i in range(len(s)):
            C._surface_of.cache_clear()
            surf, c, w = clock(C.body_surface, betas[i])
            t["body"][0].append(c), t["body"][1].append(w)
            _, c, w = clock(C.resolve_contact, verts[i], faces, surf)
            t["resolve"][0].append(c), t["resolve"][1].append(w)
            _, c, w = clock(model.from_params, s.params[i], s.material[i], betas[i])
            t["from_params"][0].append(c), t["from_params"][1].append(w)
    out["timing"] = {k: stats(*v) for k, v in t.items()}
    return out


def format_report(res: dict) -> str:
    lines = ["Penetration: % of vertices > 2 mm inside the body (mean over drapes, worst drape), before -> after",
             f"{'type':8}{'from':8}{'n':>5}{'before %':>10}{'worst %':>9}{'after %':>9}{'worst %':>9}{'moved %':>9}"
             f"{'edge p99':>10}{'edge max':>10}{'far mm':>8}"]
    for t, r in res.items():
        for src in ("params", "sketch"):
            c = r[src]
            lines.append(f"{t:8}{src:8}{r['n']:>5}{c['inside_before_pct']:>10.2f}{c['worst_before_pct']:>9.1f}"
                         f"{c['inside_after_pct']:>9.2f}{c['worst_after_pct']:>9.1f}{c['moved_pct']:>9.1f}"
                         f"{c['edge_change_p99']:>10.3f}{c['edge_change_max']:>10.2f}{c['far_move_max_mm']:>8.2f}")
    lines.append("Cost per query, one core (ms): median / p95, CPU and wall")
    for t, r in res.items():
        for k, v in r["timing"].items():
            lines.append(f"  {t:8}{k:12} CPU {v['cpu_ms_median']:6.2f} / {v['cpu_ms_p95']:6.2f}   "
                         f"wall {v['wall_ms_median']:6.2f} / {v['wall_ms_p95']:6.2f}   ({r['vertices']} vertices)")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--store", required=True)
    p.add_argument("--split", choices=("test", "train", "all"), default="all")
    p.add_argument("--mlflow-uri")
    p.add_argument("--alias", default="candidate")
    p.add_argument("--model", help="a model folder, or a folder of <type>/ model folders")
    p.add_argument("--types", help="only these types (T,..)")
    p.add_argument("--repeats", type=int, default=2, help="timing passes over the samples")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    from garment_ops.dataset.store import normalise_url
    from garment_ops.errors import GarmentError
    from garment_ops.learn.data import index_store, read_samples
    from workflows.evaluate import load_models

    try:
        types = [t.strip() for t in args.types.split(",")] if args.types else None
        models = load_models(mlflow_uri=args.mlflow_uri, alias=args.alias, model_dir=args.model, types=types)
        url = normalise_url(args.store)
        res = {}
        for t, (model, _, source) in models.items():
            tc = model.meta.get("train_config", {})
            idx = index_store(url, t, val_fraction=float(tc.get("val_fraction", 0.1)), seed=int(tc.get("seed", 0)))
            s = read_samples(url, t, idx.part("train+val" if args.split == "train" else args.split))
            res[t] = {"source": source, **bench_type(model, s, args.repeats)}
    except GarmentError as exc:
        print(f"bench_contact: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(res, indent=1) if args.json else format_report(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
