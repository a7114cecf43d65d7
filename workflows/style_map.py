"""Fit the closed-form style maps (:mod:`garment_ops.learn.stylemap`) into a trained model that
has none (models trained before they existed): ``python -m workflows.style_map``.

    python -m workflows.style_map --model DIR --store STORE --out DIR [--json]

Reads the model's own training part of STORE (the train split minus the validation part, as
training drew it from the model's val_fraction and seed), fits both maps and writes a copy
of the model folder to --out with ``style_maps.npz`` (the input folder is not changed).
Prints the maps' train / validation pair correlations.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from garment_ops.errors import GarmentError


def fit_into(model_dir: str, store: str, out: str) -> dict:
    """Fit the maps of the model in ``model_dir`` on ``store``, save the model to ``out``; returns the figures."""
    import numpy as np

    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.learn.features import hog_features
    from garment_ops.learn.model import GarmentModel
    from garment_ops.learn.stylemap import fit_model_style_maps

    model = GarmentModel.load(model_dir)
    tc = model.meta.get("train_config", {})
    idx = index_store(store, model.garment_type, val_fraction=tc.get("val_fraction", 0.1), seed=tc.get("seed", 0))
    parts = []
    for rows in (idx.train, idx.val):
        s = read_samples(store, model.garment_type, rows)
        parts.append((model.space.normalise(s.params, s.material, s.betas), hog_features(s.sketches[:, 0]).astype(np.float64)))
    (p, h), (vp, vh) = parts
    maps = fit_model_style_maps(model, p, h, vp, vh)
    src, dst = Path(model_dir).resolve(), Path(out).resolve()
    if src != dst:
        shutil.copytree(src, dst, dirs_exist_ok=True)
    model.save(dst)
    return {"model": str(dst), "garment_type": model.garment_type, "train": len(p), "val": len(vp),
            "maps": {sp: {"alpha": m.alpha, **m.figures} for sp, m in maps.items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m workflows.style_map", description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", required=True, metavar="DIR")
    ap.add_argument("--store", required=True)
    ap.add_argument("--out", required=True, metavar="DIR")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    try:
        res = fit_into(a.model, a.store, a.out)
    except (GarmentError, OSError) as exc:
        print(f"style_map: error: {exc}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(res, indent=1))
    else:
        for sp, f in res["maps"].items():
            print(f"{res['garment_type']} {sp} map: pair correlation with HOG distances {f['train_corr']:.3f} (train, "
                  f"{res['train']} drapes), {f.get('val_corr', float('nan')):.3f} (validation, {res['val']}); {res['model']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
