"""Does retargeting keep a design's look? Simulated check and latency of style-preserving retargeting.

    python benchmarks/bench_retarget.py [--store ../shared/datasets/train-v1.zarr] [--type skirt]
        [--k 6] [--offset 0] [--bodies 2] [--body-seed 1000] (--model DIR | --mlflow-uri URI [--alias production])
        [--max-iter 50] [--proximity W .. | --variants METRIC:PROXIMITY:RADIUS ..] [--budget-s 150] [--json]

For each of the first ``--k`` ok samples of the store's test split (design G, material, body B,
its simulated drape and clean sketch) and ``--bodies`` target bodies B' each (``sample_betas``
of seeds ``body-seed + k * bodies + j``):

- retarget with the model (:func:`garment_ops.learn.retarget.retarget`): G' for B';
- drape G' on B' and the naive G on B' with Newton (the project's Draper, the store's resolution);
- sketch both drapes (clean ``render_sketch``) and compare their HOG descriptors with the original
  sketch (the sample's own, drawn from its drape on B).

Reports how often the retargeted drape's sketch is closer in HOG to the original than the naive
one's (the paper's claim, 80 %; issue 21's target >= 60 % in every type), the same on the model's
predicted drapes (no simulation), the style distances, and ms per retarget on one thread: the optimisation alone
and with the sewability check (a body measurement and a pattern build per body). Because HOG
of a clean sketch follows every fold line (measured: moving the body 5 % of the way to B'
already costs 2-4 of the ~6 a whole new body costs), it also reports a geometric check that
ignores folds: each drape framed as the sketch frames it (frontal bounding box centred,
divided by its diagonal) and its mean vertex distance to the original drape, framed alike.
``--proximity 0 0.3 1`` compares weights of the proximal term (one naive drape serves all);
``--variants siamese:0:1 params:0:0.25`` compares style metrics (``retarget``'s ``metric``) with a
proximal weight and a trust radius each (``siamese:0:1`` is the objective before the closed-form
maps: the Siamese network, no proximal term, the whole box).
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
    p.add_argument("--offset", type=int, default=0, help="skip this many test samples first (new designs for a second run)")
    p.add_argument("--bodies", type=int, default=2, help="target bodies per sample")
    p.add_argument("--body-seed", type=int, default=1000)
    p.add_argument("--model", metavar="DIR", help="a model folder or a folder of <type>/ model folders")
    p.add_argument("--mlflow-uri", metavar="URI")
    p.add_argument("--alias", default="production")
    p.add_argument("--max-iter", type=int, default=None)
    p.add_argument("--proximity", type=float, nargs="+", default=None, metavar="W",
                   help="proximal weight(s) of the retargeting objective to compare (default: the library's)")
    p.add_argument("--variants", nargs="+", default=None, metavar="M:W:R",
                   help="metric:proximity:trust_radius settings to compare (e.g. siamese:0:1 params:0:0.25)")
    p.add_argument("--budget-s", type=float, default=150.0, help="simulation CPU budget per drape attempt")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    def log(line: str) -> None:  # progress on stderr, with --json too
        print(line, file=sys.stderr, flush=True)

    import numpy as np
    import torch

    torch.set_num_threads(1)
    from garment_ops.body import make_body, measure, sample_betas
    from garment_ops.drape import DrapeSettings, Draper
    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.learn.features import hog_features
    from garment_ops.learn.retarget import DEFAULT_MAX_ITER, DEFAULT_PROXIMITY, DEFAULT_TRUST_RADIUS, retarget
    from garment_ops.patterns import make_sample
    from garment_ops.sketch import render_sketch
    from workflows.retarget import load_model

    model, source = load_model(args.type, mlflow_uri=args.mlflow_uri, alias=args.alias, model_dir=args.model)
    max_iter = args.max_iter or DEFAULT_MAX_ITER
    if args.variants:
        variants = {}
        for spec in args.variants:
            metric, w, r = (spec.split(":") + ["", ""])[:3]
            variants[spec] = {"metric": metric or "auto", "proximity": float(w or DEFAULT_PROXIMITY),
                              "trust_radius": float(r or DEFAULT_TRUST_RADIUS)}
    else:
        variants = {f"{float(v):g}": {"proximity": float(v)}
                    for v in (args.proximity if args.proximity is not None else [DEFAULT_PROXIMITY])}
    idx = index_store(args.store, args.type)
    rows_idx = idx.test[args.offset: args.offset + args.k]
    s = read_samples(args.store, args.type, rows_idx)
    resolution = idx.attrs.get("resolution", "coarse")
    faces = model.template.faces
    scfg = model.sketch_config()
    draper = Draper(DrapeSettings(budget_s=args.budget_s))
    log(f"model {source}; {len(s)} {args.type} test samples x {args.bodies} bodies; warming the simulator ...")
    compile_s = draper.warm_up()

    def hog(img):  # each image on its own: the store's sketches are uint8, rendered ones float in [0, 1]
        return hog_features(np.asarray(img)[None])[0].astype(np.float64)

    def simulate(params: dict, material: dict, bt):
        body = make_body(bt)
        smp = make_sample(args.type, params, measure(body), material, resolution, betas=bt)
        res = draper.drape(smp, body, retry=True)
        ok = res.ok and res.verts is not None and np.isfinite(res.verts).all()
        return (res.verts if ok else None), res.status + ("" if ok else f" ({res.reason})"), float(res.seconds)

    def dist(verts, h_orig) -> float:
        return float(np.linalg.norm(hog(render_sketch(verts, faces, scfg)) - h_orig))

    def framed(verts) -> np.ndarray:
        """Vertices as the frontal sketch frames them: x, z about the centre of their frontal
        bounding box and y about its mean, divided by the box's diagonal (the framing rule)."""
        v = np.asarray(verts, np.float64)
        lo, hi = v[:, [0, 2]].min(0), v[:, [0, 2]].max(0)
        c = np.array([(lo[0] + hi[0]) / 2, v[:, 1].mean(), (lo[1] + hi[1]) / 2])
        return (v - c) / np.linalg.norm(hi - lo)

    def frame_dist(verts, f_orig) -> float:  # % of the framed diagonal, mean per vertex
        return float(100.0 * np.linalg.norm(framed(verts) - f_orig, axis=1).mean())

    t_opt = {v: [] for v in variants}
    t_full = {v: [] for v in variants}
    rows = []
    t_start = time.perf_counter()
    for i in range(len(s)):
        seeds = [args.body_seed + (args.offset + i) * args.bodies + j for j in range(args.bodies)]
        targets = np.stack([sample_betas(np.random.default_rng(sd)) for sd in seeds])
        g, mat, b = s.params[i], s.material[i], s.betas[i]
        h_orig = hog(s.sketches[i, 0])  # the sample's own clean sketch (its drape on B)
        f_orig = framed(s.verts[i])
        by_variant = {}
        for v in variants:
            t0 = time.perf_counter()
            by_variant[v] = retarget(model, g, mat, b, targets, max_iter=max_iter, **variants[v])
            t_full[v].append((time.perf_counter() - t0) / len(targets))
            t0 = time.perf_counter()
            retarget(model, g, mat, b, targets, max_iter=max_iter, check_sewable=False, **variants[v])
            t_opt[v].append((time.perf_counter() - t0) / len(targets))
        naive_params = {sp["name"]: float(x) for sp, x in zip(model.space.param_specs, g)}
        for j, bt in enumerate(targets):
            r0 = by_variant[next(iter(variants))][j]
            v_nai, st_nai, sec = simulate(naive_params, r0.material, bt)
            row = {"sample": int(s.index[i]), "body": j, "body_seed": seeds[j], "sim_naive": st_nai,
                   "hog_pred_naive": dist(r0.naive_verts, h_orig),
                   "sim_seconds": sec, "variants": {}}
            if v_nai is not None:
                row["hog_sim_naive"] = dist(v_nai, h_orig)
                row["frame_sim_naive"] = frame_dist(v_nai, f_orig)
            for v in variants:
                r = by_variant[v][j]
                v_ret, st_ret, sec = simulate(r.params, r.material, bt)
                row["sim_seconds"] += sec
                cell = {"style": r.style_distance, "style_naive": r.naive_style_distance, "metric": r.metric,
                        "iterations": r.iterations, "sewable": r.sewable,
                        "fallback": r.fallback, "sim": st_ret, "hog_pred": dist(r.verts, h_orig), "params": r.params}
                if v_ret is not None:
                    cell["hog_sim"] = dist(v_ret, h_orig)
                    cell["frame_sim"] = frame_dist(v_ret, f_orig)
                row["variants"][v] = cell
            rows.append(row)
            log(f"  #{row['sample']} body {j}: HOG to the original sketch, simulated: naive "
                f"{_f(row.get('hog_sim_naive'))}, retargeted " + ", ".join(
                    f"{_f(c.get('hog_sim'))} ({v}, style {c['style_naive']:.3f} -> {c['style']:.3f})"
                    for v, c in row["variants"].items()) + f"; {row['sim_seconds']:.0f} wall s of drapes")

    def share(v, key: str):
        pairs = [(r[f"{key}_naive"], r["variants"][v][key]) for r in rows
                 if f"{key}_naive" in r and key in r["variants"][v]]
        wins = sum(rt < nv for nv, rt in pairs)
        return (100.0 * wins / len(pairs) if pairs else None), wins, len(pairs)

    out = {"store": args.store, "type": args.type, "model": source, "k": len(s), "bodies": args.bodies,
           "max_iter": max_iter, "resolution": resolution, "compile_s": compile_s,
           "drapes_failed": sum((r["sim_naive"] != "ok") + sum(c["sim"] != "ok" for c in r["variants"].values())
                                for r in rows),
           "mean_hog_sim_naive": _mean(r.get("hog_sim_naive") for r in rows),
           "mean_frame_sim_naive": _mean(r.get("frame_sim_naive") for r in rows),
           "mean_hog_pred_naive": _mean(r["hog_pred_naive"] for r in rows),
           "variants": {}, "rows": rows}
    for v in variants:
        sp_, sw, sn = share(v, "hog_sim")
        pp, pw, pn = share(v, "hog_pred")
        fp, fw, fn = share(v, "frame_sim")
        out["variants"][v] = {
            "simulated_closer_pct": sp_, "simulated_closer": [sw, sn], "predicted_closer_pct": pp, "predicted_closer": [pw, pn],
            "frame_closer_pct": fp, "frame_closer": [fw, fn],
            "mean_frame_sim": _mean(r["variants"][v].get("frame_sim") for r in rows),
            "mean_hog_sim": _mean(r["variants"][v].get("hog_sim") for r in rows),
            "mean_hog_pred": _mean(r["variants"][v]["hog_pred"] for r in rows),
            "settings": variants[v], "metric": rows[0]["variants"][v]["metric"] if rows else None,
            "mean_style": _mean(r["variants"][v]["style"] for r in rows),
            "mean_style_naive": _mean(r["variants"][v]["style_naive"] for r in rows),
            "mean_iterations": _mean(r["variants"][v]["iterations"] for r in rows),
            "ms_per_retarget": 1000 * statistics.median(t_opt[v]),
            "ms_per_retarget_with_sew_check": 1000 * statistics.median(t_full[v]),
        }
    out["wall_s"] = time.perf_counter() - t_start
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"{args.type}: {len(s)} test samples x {args.bodies} bodies, model {source}; HOG distance of each "
          "sketch to the sample's own (simulated drapes; the model's predicted drapes in brackets)")
    head = " sample body  naive          " + "".join(f"  {v:<18}" for v in variants)
    print(head)
    for r in rows:
        cells = "".join(f"  {_f(c.get('hog_sim')):>6} ({c['hog_pred']:.2f})" for c in r["variants"].values())
        print(f" {r['sample']:>6} {r['body']:>4}  {_f(r.get('hog_sim_naive')):>6} ({r['hog_pred_naive']:.2f}){cells}")
    for v, o in out["variants"].items():
        print(f"{v} (metric {o['metric']}): retargeted sketch closer to the original than the naive one: simulated "
              f"{_pct(o['simulated_closer_pct'])} ({o['simulated_closer'][0]} of {o['simulated_closer'][1]}; target >= 60 %), "
              f"predicted {_pct(o['predicted_closer_pct'])} ({o['predicted_closer'][0]} of {o['predicted_closer'][1]}); "
              f"mean HOG distance {_f(o['mean_hog_sim'])} (naive {_f(out['mean_hog_sim_naive'])}); style distance "
              f"{o['mean_style']:.3f} (naive {o['mean_style_naive']:.3f}); {o['ms_per_retarget']:.0f} ms per body on one "
              f"thread ({o['mean_iterations']:.0f} L-BFGS-B iterations), {o['ms_per_retarget_with_sew_check']:.0f} ms with "
              "the sewability check")
        print(f"  framed geometry (mean vertex distance in % of the sketch diagonal): retargeted closer "
              f"{_pct(o['frame_closer_pct'])} ({o['frame_closer'][0]} of {o['frame_closer'][1]}), mean "
              f"{_f(o['mean_frame_sim'])} % (naive {_f(out['mean_frame_sim_naive'])} %)")
    print(f"{out['drapes_failed']} drapes failed; wall {out['wall_s']:.0f} s (simulator warm-up {compile_s:.0f} s)")
    return 0


def _f(v) -> str:
    return "n/a" if v is None else f"{v:.3f}"


def _pct(v) -> str:
    return "n/a" if v is None else f"{v:.0f} %"


def _mean(values):
    vals = [v for v in values if v is not None]
    return statistics.fmean(vals) if vals else None


if __name__ == "__main__":
    sys.exit(main())
