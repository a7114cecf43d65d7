"""Simulate designs with Newton: the service's simulation hand-off and the evaluation's check.

The shape space (:mod:`garment_ops.learn`) learns from stored drapes and never simulates;
draping a design is orchestration, so it lives here, once: :func:`simulate_design` drapes
one design (the service's simulation task calls it), and
:func:`simulate_predictions` drapes what a model inferred from sketches and measures how
far the model's own mesh is from that drape (``python -m workflows.evaluate --simulate N``).

Both run :class:`~garment_ops.drape.Draper` on the CPU in this process; no Ray.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from garment_ops.errors import GarmentError
from garment_ops.learn.design import Design

if TYPE_CHECKING:
    from garment_ops.learn.data import Samples
    from garment_ops.learn.model import GarmentModel

__all__ = ["simulate_design", "simulate_predictions"]


def _draper(budget_s: float):
    from garment_ops.drape import DrapeSettings, Draper

    return Draper(DrapeSettings(budget_s=budget_s))


def simulate_design(design: Design, resolution: str = "coarse", budget_s: float = 120.0, *, draper=None) -> dict:
    """Drape a design with Newton (``draper``, or a new :class:`~garment_ops.drape.Draper`
    with ``budget_s`` seconds). Returns {"status", "reason", "seconds", "verts" (V, 3)
    metres or None, "faces", "uv", "quality" (the drape report), "message"}; a body or
    pattern that cannot be made is a ``failed`` result with reason ``pattern_error`` (and
    only "status", "reason", "message", "verts"), not an exception."""
    from garment_ops.body import make_body, measure
    from garment_ops.patterns import make_sample

    try:
        body = make_body(design.betas)
        sample = make_sample(design.garment_type, design.params, measure(body), design.material, resolution,
                             betas=design.betas)
    except GarmentError as exc:
        return {"status": "failed", "reason": "pattern_error", "message": str(exc)[:300], "verts": None}
    res = (draper or _draper(budget_s)).drape(sample, body, retry=True)
    ok = res.verts is not None and bool(np.isfinite(res.verts).all())
    return {"status": res.status, "reason": res.reason, "seconds": float(res.seconds),
            "verts": res.verts if ok else None, "faces": res.faces, "uv": res.uv, "quality": res.report(),
            "message": res.message}


def simulate_predictions(model: GarmentModel, s: Samples, n: int, resolution: str, *, budget_s: float = 120.0,
                         draper=None, log=print) -> dict:
    """For the first ``n`` samples of ``s``: infer (G, material, B) from the clean sketch,
    drape them with Newton, and report per sample the mean vertex distance (mm) between
    the predicted mesh and that drape (``pred_vs_sim_mm``) and between that drape and the
    sample's own drape (``sim_vs_truth_mm``). Returns {"samples": [...], "mean_pred_vs_sim_mm", ...}."""
    from garment_ops.learn.metrics import vertex_error

    draper = draper or _draper(budget_s)
    rows = []
    for i in range(min(int(n), len(s))):
        params, material, betas, verts = model.from_sketch(s.sketches[i, 0])
        res = simulate_design(Design(model.garment_type, params, material, betas), resolution, draper=draper)
        row = {"index": int(s.index[i]), "status": res["status"], "reason": res["reason"]}
        if res["reason"] == "pattern_error":
            row["message"] = res["message"][:200]
            rows.append(row)
            continue
        row["seconds"] = res["seconds"]
        sim = res["verts"]
        if sim is not None and sim.shape == verts.shape:
            row["pred_vs_sim_mm"] = float(1000 * vertex_error(verts[None], sim[None])[0])
            row["sim_vs_truth_mm"] = float(1000 * vertex_error(sim[None], s.verts[i][None])[0])
            row["pred_vs_truth_mm"] = float(1000 * vertex_error(verts[None], s.verts[i][None])[0])
        rows.append(row)
        log(f"simulate {model.garment_type} #{row['index']}: {row['status']}"
            + (f", predicted mesh {row['pred_vs_sim_mm']:.1f} mm from its drape" if "pred_vs_sim_mm" in row else ""))
    out: dict = {"n": len(rows), "ok": sum(r["status"] == "ok" for r in rows), "samples": rows}
    for k in ("pred_vs_sim_mm", "sim_vs_truth_mm", "pred_vs_truth_mm"):
        vals = [r[k] for r in rows if k in r]
        out[f"mean_{k}"] = float(np.mean(vals)) if vals else None
    return out
