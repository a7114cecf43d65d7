"""Training throughput and inference latency of the shared shape space.

    python benchmarks/bench_learn.py [--store ../shared/datasets/train-v1.zarr] [--type skirt]
        [--epochs 8] [--workers 1 2] [--feature hog] [--queries 50] [--json]

- training samples per second on this machine with 1 and 2 Ray Train workers (DDP on CPU):
  training drapes / median epoch time, over ``--epochs`` epochs of a real Ray Train run
  (MLflow off, no registration; Ray and worker start-up are printed apart);
- inference on one CPU thread: ms per sketch -> (params, mesh) (HOG included) and per
  params -> mesh, median over ``--queries`` queries of a model trained by the 1-worker run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--store", default=str(Path(__file__).resolve().parents[2] / "shared" / "datasets" / "train-v1.zarr"))
    p.add_argument("--type", default="skirt")
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--feature", default="hog", choices=("hog", "cnn"))
    p.add_argument("--queries", type=int, default=50)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)

    import numpy as np
    import torch

    from garment_ops.learn.config import TrainConfig
    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.learn.model import GarmentModel, ModelConfig
    from workflows.train import run_train

    out = {"store": args.store, "type": args.type, "feature": args.feature, "training": {}, "inference_ms": {}}
    model_dir = None
    for w in args.workers:
        with tempfile.TemporaryDirectory() as tmp:
            cfg = TrainConfig(store=args.store, garment_types=(args.type,), epochs=args.epochs, patience=0,
                              style_epochs=1, baseline=False, workers=w, mlflow_uri="off", register=False,
                              storage_path=tmp, checkpoint_every=10**5, model=ModelConfig(feature=args.feature),
                              name=f"bench-w{w}")
            t0 = time.monotonic()
            rep = run_train(cfg, fresh=True)
            wall = time.monotonic() - t0
            r = rep.types[args.type]
            hist = json.loads(Path(r.model_dir).joinpath("model.json").read_text())["meta"]
            ep = r.samples_per_s
            out["training"][w] = {"samples_per_s": ep, "train_samples": hist["data"]["train"], "wall_s": wall,
                                  "epochs": r.epochs_run, "ray_train_s": r.train_seconds}
            print(f"training, {w} worker(s): {ep:.0f} samples/s ({hist['data']['train']} drapes, median epoch), "
                  f"{wall:.0f} s wall for {r.epochs_run} epochs incl. Ray start, HOG features and evaluation",
                  file=sys.stderr, flush=True)
            if model_dir is None:
                keep = Path(tempfile.mkdtemp(prefix="bench-model-"))
                import shutil

                shutil.copytree(r.model_dir, keep / "model")
                model_dir = keep / "model"
    if len(out["training"]) == 2:
        a, b = (out["training"][w]["samples_per_s"] for w in sorted(out["training"]))
        out["training"]["scaling"] = b / a if a else None

    torch.set_num_threads(1)
    model = GarmentModel.load(model_dir)
    idx = index_store(args.store, args.type)
    s = read_samples(args.store, args.type, idx.part("all")[: args.queries])
    sk = s.sketches[:, 0]

    def timed(fn, items):
        fn(items[0])  # warm
        ts = []
        for it in items:
            t0 = time.perf_counter()
            fn(it)
            ts.append(1000 * (time.perf_counter() - t0))
        return statistics.median(ts), float(np.percentile(ts, 95))

    out["inference_ms"]["sketch_to_params_and_mesh"] = timed(model.from_sketch, list(sk))
    rows = list(zip(s.params, s.material, s.betas))
    out["inference_ms"]["params_to_mesh"] = timed(lambda r: model.from_params(r[0], r[1], r[2]), rows)
    from garment_ops.learn.features import hog_features

    out["inference_ms"]["hog_only"] = timed(lambda im: hog_features(im[None]), list(sk))
    if args.json:
        print(json.dumps(out, indent=2, default=float))
    else:
        print(f"shape space ({args.feature}, {args.type}, {args.store})")
        for w, r in out["training"].items():
            if w != "scaling":
                print(f"  training with {w} worker(s): {r['samples_per_s']:.0f} samples/s")
        if out["training"].get("scaling"):
            print(f"  2-worker / 1-worker throughput: {out['training']['scaling']:.2f}x")
        for k, (med, p95) in out["inference_ms"].items():
            print(f"  {k.replace('_', ' ')}: {med:.1f} ms median, {p95:.1f} ms p95 (one thread)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
