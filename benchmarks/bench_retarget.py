"""Does retargeting keep a design's look? Simulated check and latency of style-preserving retargeting.

    python benchmarks/bench_retarget.py [--store ../shared/datasets/train-v1.zarr] [--type skirt]
        [--k 6] [--bodies 2] [--body-seed 1000] (--model DIR | --mlflow-uri URI [--alias production])
        [--max-iter 50] [--budget-s 150] [--json]

For each of the first ``--k`` ok samples of the store's test split (design G, material, body B,
its simulated drape and clean sketch) and ``--bodies`` target bodies B' each (``sample_betas``
of seeds ``body-seed + k * bodies + j``):

- retarget with the model (:func:`garment_ops.learn.retarget.retarget`): G' for B';
- drape G' on B' and the naive G on B' with Newton (the project's Draper, the store's resolution);
- sketch both drapes (clean ``render_sketch``) and compare their HOG descriptors with the original
  sketch (the sample's own, drawn from its drape on B).

Reports how often the retargeted drape's sketch is closer in HOG to the original than the naive
one's (the paper's claim; target >= 80 %), the same on the model's predicted drapes (no
simulation), the style distances, and ms per retarget on one thread: the optimisation alone
and with the sewability check (a body measurement and a pattern build per body).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

DEFAULT_STORE = Path(__file__).resolve().parents[2] / "shared" / "datasets" / "train-v1.zarr"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--store", default=str(DEFAULT_STORE))
    p.add_argument("--type", default="skirt", choices=("shirt", "skirt", "kimono"))
    p.add_argument("--k", type=int, default=6, help="test samples")
    p.add_argument("--bodies", type=int, default=2, help="target bodies per sample")
    p.add_argument("--body-seed", type=int, default=1000)
    p.add_argument("--model", metavar="DIR", help="a model folder or a folder of <type>/ model folders")
    p.add_argument("--mlflow-uri", metavar="URI")
    p.add_argument("--alias", default="production")
    p.add_argument("--max-iter", type=int, default=None)
    p.add_argument("--budget-s", type=float, default=150.0, help="simulation budget per drape attempt")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    log = (lambda *_: None) if args.json else (lambda line: print(line, file=sys.stderr, flush=True))

    import numpy as np
    import torch

    torch.set_num_threads(1)
    from garment_ops.body import make_body, measure, sample_betas
    from garment_ops.drape import DrapeSettings, Draper
    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.learn.model import hog_features
    from garment_ops.learn.retarget import DEFAULT_MAX_ITER, retarget
    from garment_ops.patterns import make_sample
    from garment_ops.sketch import SketchConfig, render_sketch
    from workflows.retarget import load_model

    model, source = load_model(args.type, mlflow_uri=args.mlflow_uri, alias=args.alias, model_dir=args.model)
    max_iter = args.max_iter or DEFAULT_MAX_ITER
    idx = index_store(args.store, args.type)
    rows_idx = idx.test[: args.k]
    s = read_samples(args.store, args.type, rows_idx)
    resolution = idx.attrs.get("resolution", "coarse")
    faces = model.template.faces
    scfg = SketchConfig(size=model.sketch_px)
    draper = Draper(DrapeSettings(budget_s=args.budget_s))
    log(f"model {source}; {len(s)} {args.type} test samples x {args.bodies} bodies; warming the simulator ...")
    compile_s = draper.warm_up()

    def hog_dist(a, b) -> float:
        h = hog_features(np.stack([a, b]))
        return float(np.linalg.norm(h[0] - h[1]))

    def simulate(params: dict, material: dict, bt):
        body = make_body(bt)
        smp = make_sample(args.type, params, measure(body), material, resolution, betas=bt)
        res = draper.drape(smp, body, retry=True)
        ok = res.ok and res.verts is not None and np.isfinite(res.verts).all()
        return (res.verts if ok else None), res.status + ("" if ok else f" ({res.reason})"), float(res.seconds)

    t_opt, t_full, rows = [], [], []
    t_start = time.perf_counter()
    for i in range(len(s)):
        targets = np.stack([sample_betas(np.random.default_rng(args.body_seed + i * args.bodies + j))
                            for j in range(args.bodies)])
        g, mat, b = s.params[i], s.material[i], s.betas[i]
        t0 = time.perf_counter()
        res = retarget(model, g, mat, b, targets, max_iter=max_iter)
        t_full.append((time.perf_counter() - t0) / len(targets))
        t0 = time.perf_counter()
        retarget(model, g, mat, b, targets, max_iter=max_iter, check_sewable=False)
        t_opt.append((time.perf_counter() - t0) / len(targets))
        original = s.sketches[i, 0]
        naive_params = {sp["name"]: float(v) for sp, v in zip(model.space.param_specs, g)}
        for j, r in enumerate(res):
            row = {"sample": int(s.index[i]), "body": j, "body_seed": args.body_seed + i * args.bodies + j,
                   "style_naive": r.naive_style_distance, "style_retargeted": r.style_distance,
                   "iterations": r.iterations, "sewable": r.sewable, "fallback": r.fallback}
            # the model's own predicted drapes, sketched (no simulation)
            row["hog_pred_naive"] = hog_dist(render_sketch(r.naive_verts, faces, scfg), original)
            row["hog_pred_retargeted"] = hog_dist(render_sketch(r.verts, faces, scfg), original)
            v_ret, st_ret, sec_ret = simulate(r.params, r.material, r.betas)
            v_nai, st_nai, sec_nai = simulate(naive_params, r.material, r.betas)
            row.update(sim_retargeted=st_ret, sim_naive=st_nai, sim_seconds=sec_ret + sec_nai)
            if v_ret is not None and v_nai is not None:
                row["hog_sim_naive"] = hog_dist(render_sketch(v_nai, faces, scfg), original)
                row["hog_sim_retargeted"] = hog_dist(render_sketch(v_ret, faces, scfg), original)
            rows.append(row)
            log(f"  #{row['sample']} body {j}: style {r.naive_style_distance:.3f} -> {r.style_distance:.3f}; "
                f"drapes {st_ret} / {st_nai} in {row['sim_seconds']:.0f} s; "
                + (f"HOG to the original: naive {row['hog_sim_naive']:.3f}, retargeted {row['hog_sim_retargeted']:.3f}"
                   if "hog_sim_naive" in row else "no HOG comparison (a drape failed)"))

    def share(key_n: str, key_r: str):
        pairs = [(r[key_n], r[key_r]) for r in rows if key_n in r]
        if not pairs:
            return None, 0, 0
        wins = sum(rt < nv for nv, rt in pairs)
        return 100.0 * wins / len(pairs), wins, len(pairs)

    sim_pct, sim_w, sim_n = share("hog_sim_naive", "hog_sim_retargeted")
    pred_pct, pred_w, pred_n = share("hog_pred_naive", "hog_pred_retargeted")
    out = {
        "store": args.store, "type": args.type, "model": source, "k": len(s), "bodies": args.bodies,
        "max_iter": max_iter, "resolution": resolution,
        "simulated_closer_pct": sim_pct, "simulated_closer": [sim_w, sim_n],
        "predicted_closer_pct": pred_pct, "predicted_closer": [pred_w, pred_n],
        "ms_per_retarget": 1000 * statistics.median(t_opt), "ms_per_retarget_with_sew_check": 1000 * statistics.median(t_full),
        "mean_style_naive": statistics.fmean(r["style_naive"] for r in rows),
        "mean_style_retargeted": statistics.fmean(r["style_retargeted"] for r in rows),
        "mean_iterations": statistics.fmean(r["iterations"] for r in rows),
        "drapes_failed": sum((r["sim_retargeted"] != "ok") + (r["sim_naive"] != "ok") for r in rows),
        "compile_s": compile_s, "wall_s": time.perf_counter() - t_start, "rows": rows,
    }
    for key in ("hog_sim_naive", "hog_sim_retargeted", "hog_pred_naive", "hog_pred_retargeted"):
        vals = [r[key] for r in rows if key in r]
        out[f"mean_{key}"] = statistics.fmean(vals) if vals else None
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"{args.type}: {len(s)} test samples x {args.bodies} bodies, model {source}")
    print(" sample body  style naive -> retargeted  HOG to original (sim) naive / retargeted  (predicted) naive / retargeted")
    for r in rows:
        sim = (f"{r['hog_sim_naive']:.3f} / {r['hog_sim_retargeted']:.3f}" if "hog_sim_naive" in r
               else f"failed: {r['sim_retargeted']} / {r['sim_naive']}")
        print(f" {r['sample']:>6} {r['body']:>4}  {r['style_naive']:>11.4f} -> {r['style_retargeted']:<11.4f}"
              f"  {sim:>35}  {r['hog_pred_naive']:>17.3f} / {r['hog_pred_retargeted']:.3f}")

    def pct(v):
        return "n/a" if v is None else f"{v:.0f} %"

    print(f"retargeted sketch closer to the original than the naive one: simulated {pct(sim_pct)} ({sim_w} of {sim_n}; "
          f"target >= 80 %), predicted {pct(pred_pct)} ({pred_w} of {pred_n})")
    print(f"mean HOG distance to the original, simulated: naive {_f(out['mean_hog_sim_naive'])}, retargeted "
          f"{_f(out['mean_hog_sim_retargeted'])}; mean style distance: naive {out['mean_style_naive']:.4f}, "
          f"retargeted {out['mean_style_retargeted']:.4f}")
    print(f"retarget on one thread: {out['ms_per_retarget']:.0f} ms per body (optimisation, {out['mean_iterations']:.0f} "
          f"L-BFGS-B iterations on average), {out['ms_per_retarget_with_sew_check']:.0f} ms with the sewability check; "
          f"{out['drapes_failed']} drapes failed; wall {out['wall_s']:.0f} s (simulator warm-up {compile_s:.0f} s)")
    return 0


def _f(v) -> str:
    return "n/a" if v is None else f"{v:.3f}"


if __name__ == "__main__":
    sys.exit(main())
