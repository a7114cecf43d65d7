"""One sample end to end: spec (seeded) -> drape -> sketches -> store.

Pure: a Ray task in ``workflows/`` calls :func:`build_sample` with its
process's warm :class:`~garment_ops.drape.Draper`. The sample's arrays are
written into its own chunks, the status last.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from garment_ops.errors import GarmentError

from . import store as S
from .samples import SampleRecord, bump_sim_count, mark_started, quality_stats, write_sample
from .config import BuildConfig
from .specs import make_spec, sample_seed


def drape_settings(config: BuildConfig):
    """The DrapeSettings of a build: the overrides, the per-sample budget
    split between the first attempt and the gentler retry (1.5x as long), and the
    build's device ("auto" resolved in this process: CUDA where Warp finds it)."""
    from garment_ops.drape.device import resolve_device
    from garment_ops.drape.settings import settings_with

    s = settings_with(config.drape)
    budget = config.time_budget_s / 2.5 if config.retry_gentler else config.time_budget_s
    return dataclasses.replace(s, budget_s=float(budget), device=resolve_device(config.device))


def build_sample(config: BuildConfig, draper, grp, garment_type: str, index: int) -> dict:
    """Make, drape, sketch and write sample ``index``; returns a summary dict
    (status, reason, seconds by phase). A finished sample is left alone."""
    from garment_ops.patterns import params as P
    from garment_ops.sketch import render_sketch

    t_start = time.perf_counter()
    current = int(grp["status"][index])
    if current != S.PENDING:  # finished before (a retried task whose first try got this far)
        return {"garment_type": garment_type, "index": index, "status": S.STATUS_NAMES[current], "skipped": True,
                "reason": None, "seconds": {}}
    mark_started(grp, index)
    stats: dict = {}
    seconds: dict = {}
    t0 = time.perf_counter()
    try:
        spec = make_spec(config, garment_type, index)
    except GarmentError as exc:
        rec = SampleRecord(S.FAILED, "pattern_error", sample_seed(config.seed, garment_type, index), stats=stats)
        write_sample(grp, index, rec)
        return {"garment_type": garment_type, "index": index, "status": "failed", "reason": "pattern_error",
                "message": str(exc), "seconds": {"total": time.perf_counter() - t_start}}
    seconds["spec"] = stats["spec_seconds"] = time.perf_counter() - t0

    result = draper.drape(spec.sample, spec.body, settings=drape_settings(config), retry=config.retry_gentler)
    bump_sim_count(grp, index)
    seconds["drape"] = stats["drape_seconds"] = result.seconds
    seconds["drape_cpu"] = stats["drape_cpu_seconds"] = result.cpu_seconds  # what the budget counts
    seconds["compile"] = stats["compile_seconds"] = result.compile_seconds
    stats.update(frames=result.frames, attempts=result.attempts, sim_time_s=result.sim_time_s)
    stats.update(quality_stats(result.quality))
    status, reason = (S.OK, "") if result.ok else (S.FAILED, result.reason or "task_error")

    sketches = None
    t0 = time.perf_counter()
    if result.verts is not None and np.all(np.isfinite(result.verts)):
        try:
            cfg = S.sketch_config_of_group(grp)
            sketches = np.stack([render_sketch(result.verts, result.faces, cfg, augment_seed=a) for a in spec.augment_seeds])
        except (GarmentError, ValueError, IndexError) as exc:
            if status == S.OK:
                status, reason = S.FAILED, "sketch_error"
            stats["sketch_error"] = str(exc)
    elif status == S.OK:  # an ok drape always has finite vertices; never store one without
        status, reason = S.FAILED, "exploded"
    seconds["sketch"] = stats["sketch_seconds"] = time.perf_counter() - t0

    rec = SampleRecord(
        status=status, reason=reason, seed=spec.seed,
        params=P.to_vector(spec.sample.params), material=P.to_vector(spec.sample.material),
        betas=spec.betas, verts=result.verts, uv=np.asarray(spec.sample.mesh.uv, np.float32),
        sketches=sketches, stats=stats,
    )
    seconds["write"] = write_sample(grp, index, rec)
    seconds["total"] = time.perf_counter() - t_start
    return {"garment_type": garment_type, "index": index, "status": S.STATUS_NAMES[status], "reason": reason or None,
            "seconds": seconds}
