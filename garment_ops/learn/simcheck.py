"""Does a predicted mesh match the simulation? Drape the parameters a model inferred from
a sketch with Newton and measure how far the model's own mesh is from that drape.

Pure: the drape module's :class:`~garment_ops.drape.Draper` on the CPU, no Ray."""

from __future__ import annotations

import numpy as np

from garment_ops.errors import GarmentError

from .data import Samples
from .metrics import vertex_error
from .model import GarmentModel


def simulate_predictions(model: GarmentModel, s: Samples, n: int, resolution: str, *, budget_s: float = 120.0,
                         draper=None, log=print) -> dict:
    """For the first ``n`` samples of ``s``: infer (G, material, B) from the clean sketch,
    drape them with Newton, and report per sample the mean vertex distance (mm) between
    the predicted mesh and that drape (``pred_vs_sim_mm``) and between that drape and the
    sample's own drape (``sim_vs_truth_mm``). Returns {"samples": [...], "mean_pred_vs_sim_mm", ...}."""
    from garment_ops.body import make_body, measure
    from garment_ops.drape import DrapeSettings, Draper
    from garment_ops.patterns import make_sample

    draper = draper or Draper(DrapeSettings(budget_s=budget_s))
    rows = []
    for i in range(min(int(n), len(s))):
        params, material, betas, verts = model.from_sketch(s.sketches[i, 0])
        row = {"index": int(s.index[i])}
        try:
            body = make_body(betas)
            sample = make_sample(model.garment_type, params, measure(body), material, resolution, betas=betas)
        except GarmentError as exc:
            row.update(status="failed", reason="pattern_error", message=str(exc)[:200])
            rows.append(row)
            continue
        res = draper.drape(sample, body, retry=True)
        row.update(status=res.status, reason=res.reason, seconds=float(res.seconds))
        if res.verts is not None and np.isfinite(res.verts).all() and res.verts.shape == verts.shape:
            row["pred_vs_sim_mm"] = float(1000 * vertex_error(verts[None], res.verts[None])[0])
            row["sim_vs_truth_mm"] = float(1000 * vertex_error(res.verts[None], s.verts[i][None])[0])
            row["pred_vs_truth_mm"] = float(1000 * vertex_error(verts[None], s.verts[i][None])[0])
        rows.append(row)
        log(f"simulate {model.garment_type} #{row['index']}: {row['status']}"
            + (f", predicted mesh {row['pred_vs_sim_mm']:.1f} mm from its drape" if "pred_vs_sim_mm" in row else ""))
    out: dict = {"n": len(rows), "ok": sum(r["status"] == "ok" for r in rows), "samples": rows}
    for k in ("pred_vs_sim_mm", "sim_vs_truth_mm", "pred_vs_truth_mm"):
        vals = [r[k] for r in rows if k in r]
        out[f"mean_{k}"] = float(np.mean(vals)) if vals else None
    return out
