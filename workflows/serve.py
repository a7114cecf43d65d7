"""The designers' service: a Ray Serve application with a FastAPI ingress.

Sketch -> garment, parameters -> drape, interpolation, style-preserving retargeting,
sewing patterns and the simulation hand-off, all under ``/v1`` (OpenAPI at
``/openapi.json``), and the web UI (``dashboards/web/dist``) at ``/``.

Models come from the MLflow registry (``garment-<type>@production`` unless told
otherwise; :mod:`workflows.tracking`) and are loaded in the replica's constructor. Each
replica checks the alias every ``reload_interval_s`` (and on ``POST /v1/admin/reload``) and
swaps a moved model in without dropping a request: a request keeps the model it started with.
Simulations run as Ray tasks, queued by one small actor so that serving keeps its cores.

Run it embedded with ``garment serve`` (local Ray, 127.0.0.1); on a cluster with
``serve deploy cluster/serve.yaml`` or the RayService in ``cluster/kuberay/rayservice.yaml``
(``build_app`` is the import path).
"""


import argparse
import base64
import json
import logging
import os
import shutil
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from garment_ops.errors import GarmentError

log = logging.getLogger("garment.serve")

REPO = Path(__file__).resolve().parents[1]
DEFAULT_UI_DIR = REPO / "dashboards" / "web" / "dist"
APP_NAME = "garment"
JOBS_ACTOR = "garment-simulations"
MEDIA_GLB = "model/gltf-binary"


@dataclass
class ServeConfig:
    """What a deployment needs; every field can come from ``serve deploy``'s ``args``."""

    mlflow_uri: str | None = None
    """Tracking/registry URI (absolute ``sqlite:////...`` or a server); None: ``model_dir`` only."""
    alias: str = "production"
    model_dir: str | None = None
    """Instead of the registry: a model folder, or one with ``<type>/model.json`` folders."""
    types: list[str] | None = None
    """Garment types to serve (None: every type registered with ``alias``)."""
    reload_interval_s: float = 30.0
    """How often a replica checks whether the alias moved (0: only on the admin call)."""
    max_upload_bytes: int = 8 * 2**20
    max_upload_pixels: int = 4096 * 4096
    max_simulations: int = 1
    """Simulations running at once (each takes one CPU); more wait in a queue."""
    max_queued_simulations: int = 16
    simulation_budget_s: float = 240.0
    ui_dir: str | None = None
    """The built UI (None: dashboards/web/dist in this checkout)."""

    @classmethod
    def from_dict(cls, d: dict | None) -> "ServeConfig":
        d = dict(d or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise GarmentError(f"unknown serve option(s) {unknown}; known: {', '.join(sorted(known))}")
        cfg = cls(**d)
        if not cfg.mlflow_uri and not cfg.model_dir:
            raise GarmentError("the service needs mlflow_uri (with alias) or model_dir")
        if cfg.mlflow_uri and cfg.mlflow_uri.startswith("sqlite:///") and not cfg.mlflow_uri.startswith("sqlite:////"):
            raise GarmentError(f"mlflow uri {cfg.mlflow_uri} is relative: give an absolute sqlite:////path/mlflow.db")
        if cfg.max_simulations < 1 or cfg.max_upload_bytes < 1024 or cfg.max_upload_pixels < 64 * 64:
            raise GarmentError("max_simulations >= 1, max_upload_bytes >= 1024 and max_upload_pixels >= 4096 expected")
        return cfg


# ---------------------------------------------------------------- models


@dataclass
class Loaded:
    """One garment type's model as a request sees it (never mutated: swapped whole)."""

    model: Any
    version: str
    source: str
    resolution: str
    faces: list
    uv: list
    directory: Path | None = None
    loaded_at: float = field(default_factory=time.time)


class ModelSet:
    """The served models: loaded at start, swapped when the registry alias moves.

    ``get(type)`` returns the current :class:`Loaded`; a swap replaces the dict entry, so a
    request that already holds the old one finishes with it."""

    def __init__(self, cfg: ServeConfig):
        self.cfg = cfg
        self._models: dict[str, Loaded] = {}
        self._lock = threading.Lock()
        self.last_check: float | None = None
        self.last_error: str | None = None
        self.swaps = 0
        self.reload()

    def _load_dir(self, d: Path, version: str, source: str) -> Loaded:
        from garment_ops.learn.design import model_resolution
        from garment_ops.learn.model import GarmentModel

        m = GarmentModel.load(d)
        return Loaded(m, version, source, model_resolution(m), np.asarray(m.template.faces, np.int64).tolist(),
                      np.round(np.asarray(m.template.uv, np.float64), 5).tolist(), d)

    def reload(self) -> dict:
        """Load what is missing and swap what moved; returns {type: version} now served."""
        with self._lock:
            self.last_check = time.time()
            if self.cfg.model_dir:
                self._from_dir()
            else:
                self._from_registry()
            return {t: v.version for t, v in self._models.items()}

    def _from_dir(self) -> None:
        root = Path(self.cfg.model_dir)
        dirs = [root] if (root / "model.json").exists() else sorted(p.parent for p in root.glob("*/model.json"))
        if not dirs and not self._models:
            raise GarmentError(f"no model in {root} (expected model.json, or <type>/model.json folders)")
        for d in dirs:
            stamp = str(int((d / "weights.pt").stat().st_mtime)) if (d / "weights.pt").exists() else "0"
            cur = next((v for v in self._models.values() if v.directory == d), None)
            if cur is not None and cur.version == stamp:
                continue
            new = self._load_dir(d, stamp, str(d))
            if self.cfg.types and new.model.garment_type not in self.cfg.types:
                continue
            self._swap(new.model.garment_type, new, keep_dir=True)

    def _from_registry(self) -> None:
        from workflows import tracking as T

        uri, alias = self.cfg.mlflow_uri, self.cfg.alias
        T.setup_uri(uri)
        wanted = self.cfg.types or T.registered_types(uri, alias)
        if not wanted and not self._models:
            raise GarmentError(f"no registered garment model has the alias {alias!r} in {uri}")
        errors = []
        for t in wanted:
            try:
                version = T.resolve_version(uri, T.registered_name(t), alias)
                if t in self._models and self._models[t].version == version:
                    continue
                d, version = T.download_model(uri, t, alias, version)
                self._swap(t, self._load_dir(d, version, f"{T.registered_name(t)} version {version} (@{alias})"))
            except Exception as exc:  # noqa: BLE001 - keep serving what is loaded; say why
                errors.append(f"{t}: {str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__}")
        self.last_error = "; ".join(errors) or None
        if errors and not self._models:
            raise GarmentError(f"no model could be loaded: {self.last_error}")

    def _swap(self, t: str, new: Loaded, keep_dir: bool = False) -> None:
        old = self._models.get(t)
        self._models[t] = new
        if old is not None:
            self.swaps += 1
            log.info("garment serve: %s model %s replaced by %s", t, old.version, new.version)
            if not keep_dir and old.directory is not None and old.directory != new.directory:
                # the download's temporary folder (the model is in memory now)
                import tempfile

                tmp = Path(tempfile.gettempdir()).resolve()
                top = next((p for p in [old.directory, *old.directory.parents]
                            if p.parent == tmp and p.name.startswith(f"garment-{t}-v")), None)
                if top is not None:
                    shutil.rmtree(top, ignore_errors=True)

    def get(self, t: str) -> Loaded:
        m = self._models.get(t)
        if m is None:
            raise NotServed(t, sorted(self._models))
        return m

    @property
    def types(self) -> list[str]:
        return sorted(self._models)

    def status(self) -> dict:
        return {t: {"version": v.version, "source": v.source, "resolution": v.resolution,
                    "alias": None if self.cfg.model_dir else self.cfg.alias, "loaded_at": v.loaded_at}
                for t, v in sorted(self._models.items())}


class NotServed(GarmentError):
    def __init__(self, t: str, served: list[str]):
        super().__init__(f"no model is served for garment type {t!r}; served: {', '.join(served) or 'none'}")


# ---------------------------------------------------------------- simulations


def _simulate_task(design: dict, resolution: str, budget_s: float) -> dict:
    """A Ray task: drape one design with Newton (one CPU)."""
    from garment_ops.learn.design import check_design
    from workflows.simulate import simulate_design

    d = check_design(design["type"], design["params"], design["material"], design["betas"])
    out = simulate_design(d, resolution, budget_s)
    if out.get("verts") is not None:
        out["verts"] = np.asarray(out["verts"], np.float64)
    return out


class SimulationJobs:
    """A small actor (zero CPUs) that queues simulation tasks and keeps their results.

    Every replica reaches the same one by name, so an id given by one replica can be
    polled at any other. A task whose worker died is a ``failed`` job with the reason."""

    def __init__(self, max_running: int = 1, max_queued: int = 16, keep: int = 64):
        self.max_running, self.max_queued, self.keep = int(max_running), int(max_queued), int(keep)
        self.jobs: dict[str, dict] = {}
        self.queue: list[str] = []
        self.refs: dict[str, Any] = {}

    def submit(self, design: dict, resolution: str, budget_s: float) -> dict:
        self._poll()
        if len(self.queue) >= self.max_queued:
            return {"error": f"{len(self.queue)} simulations are waiting already; try again later"}
        jid = uuid.uuid4().hex[:16]
        self.jobs[jid] = {"id": jid, "status": "queued", "submitted": time.time(), "design": design,
                          "resolution": resolution, "budget_s": budget_s}
        self.queue.append(jid)
        self._start()
        return {"id": jid, "status": self.jobs[jid]["status"]}

    def _start(self) -> None:
        import ray

        task = ray.remote(num_cpus=1, max_retries=0)(_simulate_task)
        while self.queue and len(self.refs) < self.max_running:
            jid = self.queue.pop(0)
            j = self.jobs[jid]
            self.refs[jid] = task.remote(j["design"], j["resolution"], j["budget_s"])
            j.update(status="running", started=time.time())

    def _poll(self) -> None:
        import ray

        if self.refs:
            ready, _ = ray.wait(list(self.refs.values()), num_returns=len(self.refs), timeout=0)
            done = {r.hex() for r in ready}
            for jid, ref in list(self.refs.items()):
                if ref.hex() not in done:
                    continue
                j = self.jobs[jid]
                del self.refs[jid]
                j["finished"] = time.time()
                try:
                    res = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - a killed worker, an OOM: a recorded failure
                    j.update(status="failed", reason="worker_died" if "died" in str(exc).lower() else "task_error",
                             error=str(exc).splitlines()[0][:300] if str(exc) else type(exc).__name__)
                    continue
                if res.get("verts") is None:
                    j.update(status="failed", reason=res.get("reason") or "no_drape",
                             error=res.get("message") or f"the drape failed ({res.get('reason')})",
                             quality=res.get("quality"))
                else:
                    j.update(status="done", result=res)
        self._start()
        finished = [k for k, j in self.jobs.items() if j["status"] in ("done", "failed")]
        for k in sorted(finished, key=lambda k: self.jobs[k].get("finished", 0))[:-self.keep or None]:
            if len(finished) > self.keep:
                self.jobs.pop(k, None)
                finished.remove(k)

    def status(self, jid: str) -> dict | None:
        self._poll()
        j = self.jobs.get(jid)
        if j is None:
            return None
        now = time.time()
        out = {"id": jid, "status": j["status"], "design": j["design"], "resolution": j["resolution"],
               "elapsed_s": round((j.get("finished") or now) - j["submitted"], 2)}
        if j["status"] == "queued":
            out["position"] = self.queue.index(jid) + 1 if jid in self.queue else 0
        if "started" in j:
            out["running_s"] = round((j.get("finished") or now) - j["started"], 2)
        if j["status"] == "failed":
            out.update(reason=j.get("reason"), error=j.get("error"))
        if j["status"] == "done":
            r = j["result"]
            out.update(verts=r["verts"], faces=r["faces"], uv=r["uv"], quality=r.get("quality"),
                       drape_status=r["status"], seconds=r.get("seconds"))
        return out


# ---------------------------------------------------------------- the service (no HTTP)


class DesignService:
    """What the endpoints do, in plain Python: models in, JSON-ready dicts out."""

    def __init__(self, cfg: ServeConfig):
        import torch

        threads = int(os.environ.get("GARMENT_SERVE_THREADS", "1"))
        torch.set_num_threads(threads)
        try:  # one BLAS thread per request thread: pools per replica only fight over the cores
            from threadpoolctl import threadpool_limits

            self._blas = threadpool_limits(threads)
        except ImportError:  # pragma: no cover
            self._blas = None
        self.cfg = cfg
        self.models = ModelSet(cfg)
        self._jobs = None
        self._stop = threading.Event()
        self._body_cache: dict[tuple, dict] = {}
        if cfg.reload_interval_s and cfg.reload_interval_s > 0:
            threading.Thread(target=self._watch, name="garment-model-watch", daemon=True).start()

    def _watch(self) -> None:
        while not self._stop.wait(self.cfg.reload_interval_s):
            try:
                self.models.reload()
            except Exception as exc:  # noqa: BLE001 - keep serving; readiness says why
                self.models.last_error = str(exc)[:300]

    def close(self) -> None:
        self._stop.set()

    # ------------------------------------------------------------ metadata
    def types(self) -> dict:
        from garment_ops.learn.design import describe_types

        out = describe_types()
        for t, v in out["types"].items():
            try:
                m = self.models.get(t)
                v.update(loaded=True, model_version=m.version, resolution=m.resolution)
            except NotServed:
                v.update(loaded=False, model_version=None)
        return out

    def ready(self) -> dict:
        st = self.models.status()
        return {"ready": bool(st), "models": st, "last_check": self.models.last_check,
                "last_error": self.models.last_error, "swaps": self.models.swaps}

    # ------------------------------------------------------------ designs
    def _design(self, t: str, params=None, material=None, betas=None):
        from garment_ops.learn.design import check_design

        m = self.models.get(t)  # unknown or unserved type first: 404
        return m, check_design(t, params, material, betas)

    def drape(self, t: str, params=None, material=None, betas=None) -> tuple[dict, Loaded]:
        from garment_ops.learn.design import mesh_payload

        m, d = self._design(t, params, material, betas)
        verts = m.model.from_params(d.params, d.material, d.betas)
        return {**d.to_dict(), "model_version": m.version, "mesh": mesh_payload(verts, m.faces, m.uv)}, m

    def sketch(self, t: str, image) -> tuple[dict, Loaded]:
        """``image``: a PIL image (already size-checked)."""
        from garment_ops.learn.design import check_design, mesh_payload
        from garment_ops.sketch import SketchConfig, normalize_user_sketch
        from garment_ops.sketch.io import to_uint8

        m = self.models.get(t)
        # strokes are found at twice the sketch's size at most: the output is redrawn at 1x
        sk = normalize_user_sketch(image, SketchConfig(size=m.model.sketch_px), max_side=2 * m.model.sketch_px)
        params, material, betas, verts = m.model.from_sketch(sk)
        d = check_design(t, _clip_to_ranges(t, params), _clip_to_ranges("material", material),
                         np.clip(betas, -_beta_bound(), _beta_bound()))
        return {**d.to_dict(), "model_version": m.version, "units": _units(t),
                "sketch_png_base64": _png_base64(to_uint8(sk)), "mesh": mesh_payload(verts, m.faces, m.uv)}, m

    def interpolate(self, t: str, a: dict, b: dict, steps: int) -> dict:
        from garment_ops.learn.design import check_design, mesh_payload

        m = self.models.get(t)
        da = check_design(t, a.get("params"), a.get("material"), a.get("betas"))
        db = check_design(t, b.get("params"), b.get("material"), b.get("betas"))
        za = m.model.encode_params(np.array([list(da.params.values())]), np.array([list(da.material.values())]), da.betas[None])
        zb = m.model.encode_params(np.array([list(db.params.values())]), np.array([list(db.material.values())]), db.betas[None])
        ts = np.linspace(0.0, 1.0, int(steps))
        preds = m.model.decode((1 - ts[:, None]) * za + ts[:, None] * zb)
        out = []
        for tt, p in zip(ts, preds):
            dd = check_design(t, _clip_to_ranges(t, p.params), _clip_to_ranges("material", p.material),
                              np.clip(p.betas, -_beta_bound(), _beta_bound()))
            out.append({"t": float(tt), **{k: v for k, v in dd.to_dict().items() if k != "type"},
                        "mesh": mesh_payload(p.verts, m.faces, m.uv)})
        return {"type": t, "model_version": m.version, "steps": out}

    def retarget(self, t: str, params, material, betas, targets) -> dict:
        from garment_ops.learn.design import mesh_payload
        from garment_ops.learn.retarget import retarget

        m, d = self._design(t, params, material, betas)
        res = retarget(m.model, d.params, d.material, d.betas, np.asarray(targets, np.float64), resolution=m.resolution)
        return {"type": t, "model_version": m.version, "source": d.to_dict(), "results": [
            {"betas": [float(x) for x in r.betas], "params": r.params, "material": r.material,
             "style_distance": float(r.style_distance), "naive_style_distance": float(r.naive_style_distance),
             "sewable": r.sewable, "iterations": int(r.iterations), "note": r.note,
             "mesh": mesh_payload(r.verts, m.faces, m.uv), "naive_mesh": mesh_payload(r.naive_verts, m.faces, m.uv)}
            for r in res]}

    def pattern(self, t: str, params=None, material=None, betas=None) -> dict:
        import tempfile

        from garment_ops.body import make_body, measure
        from garment_ops.patterns import make_sample
        from garment_ops.patterns.export import to_svg, write_dxf

        _, d = self._design(t, params, material, betas)
        sample = make_sample(t, d.params, measure(make_body(d.betas)), d.material, "coarse", betas=d.betas)
        with tempfile.TemporaryDirectory(prefix="gpat") as tmp:
            p = Path(tmp) / "pattern.dxf"
            write_dxf(sample, p)
            dxf = p.read_text(encoding="utf-8", errors="replace")
        return {**d.to_dict(), "svg": to_svg(sample), "dxf": dxf}

    def body(self, betas) -> dict:
        from garment_ops.body import make_body
        from garment_ops.body.model import validate_betas
        from garment_ops.learn.design import mesh_payload

        b = validate_betas(np.zeros(10) if betas is None else betas)
        key = tuple(np.round(b, 6))
        hit = self._body_cache.get(key)
        if hit is None:
            body = make_body(b)
            hit = {"betas": [float(x) for x in b], "mesh": mesh_payload(body.verts, body.faces, decimals=4)}
            if len(self._body_cache) > 32:
                self._body_cache.pop(next(iter(self._body_cache)))
            self._body_cache[key] = hit
        return hit

    # ------------------------------------------------------------ simulation hand-off
    def jobs(self):
        if self._jobs is None:
            import ray

            self._jobs = ray.remote(num_cpus=0)(SimulationJobs).options(
                name=JOBS_ACTOR, namespace="garment", get_if_exists=True, lifetime="detached",
                max_concurrency=1).remote(self.cfg.max_simulations, self.cfg.max_queued_simulations)
        return self._jobs

    def simulate(self, t: str, params=None, material=None, betas=None) -> dict:
        import ray

        m, d = self._design(t, params, material, betas)
        r = ray.get(self.jobs().submit.remote(d.to_dict(), m.resolution, self.cfg.simulation_budget_s))
        if "error" in r:
            raise Busy(r["error"])
        return r

    def simulation(self, jid: str) -> dict | None:
        import ray

        from garment_ops.learn.design import mesh_payload

        st = ray.get(self.jobs().status.remote(jid))
        if st is None:
            return None
        if st["status"] == "done":
            st["mesh"] = mesh_payload(st.pop("verts"), st.pop("faces"), st.pop("uv"))
        return st


class Busy(GarmentError):
    pass


def _png_base64(img: np.ndarray) -> str:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _specs(kind: str) -> list:
    from garment_ops.patterns import params as P
    from garment_ops.patterns.material import Material
    from garment_ops.patterns.sample import garment

    return list(P.specs(Material if kind == "material" else garment(kind).params_cls))


def _units(t: str) -> dict:
    return {s.name: s.unit for s in _specs(t)}


def _beta_bound() -> float:
    from garment_ops.body.model import BETA_BOUND

    return float(BETA_BOUND)


def _clip_to_ranges(kind: str, values: dict) -> dict:
    """A network's outputs can fall a hair outside the box: clip them onto it."""
    out = dict(values)
    for s in _specs(kind):
        if s.name in out:
            out[s.name] = float(min(max(float(out[s.name]), s.low), s.high))
    return out


# ---------------------------------------------------------------- HTTP


def make_app(service: DesignService, ui_dir: str | Path | None = None):
    """The FastAPI app over a :class:`DesignService` (what the Serve ingress serves)."""
    from fastapi import Body, FastAPI, Query, Request
    from fastapi.exceptions import RequestValidationError
    from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response
    from pydantic import BaseModel, ConfigDict, Field
    from starlette.concurrency import run_in_threadpool
    from starlette.exceptions import HTTPException

    from garment_ops.sketch.io import SketchImageError, open_image_bytes

    cfg = service.cfg
    app = FastAPI(title="garment-ops designers' service", version="1",
                  description="Sketch -> garment, parameters -> drape, interpolation, retargeting, sewing patterns "
                  "and the simulation hand-off for the shared shape space (Wang et al. 2018).")

    from typing import Literal

    from garment_ops.learn.design import describe_types

    desc = describe_types()
    GType = Literal[tuple(desc["types"])]  # noqa: N806 - a type
    bound = desc["body"]["bound"]

    def props(specs):  # the ranges in the schema: clients (and the fuzzer) see the box
        return {"properties": {s["name"]: {"type": "number", "minimum": s["low"], "maximum": s["high"],
                                           "description": f'{s["doc"]} ({s["unit"]})'} for s in specs}}

    every = {s["name"]: s for t in desc["types"].values() for s in t["params"]}
    strict = ConfigDict(extra="forbid", allow_inf_nan=False)

    def Params():  # noqa: N802
        return Field(default_factory=dict, max_length=64, json_schema_extra=props(every.values()),
                     description="garment parameters, name -> value (GET /v1/types lists each type's); missing: defaults")

    def Material():  # noqa: N802
        return Field(default_factory=dict, max_length=8, json_schema_extra=props(desc["material"]),
                     description="stretch N/m, bend N*m, shear N/m; missing: defaults")

    def Betas():  # noqa: N802
        return Field(None, min_length=10, max_length=10, json_schema_extra={"items": {"minimum": -bound, "maximum": bound}},
                     description=f"10 body-shape coefficients, each within +-{bound:g} (None: the mean body)")

    class DesignIn(BaseModel):
        model_config = ConfigDict(extra="forbid", allow_inf_nan=False, json_schema_extra={"examples": [
            {"type": "skirt", "params": {"length": 0.4, "flare": 1.8}, "material": {"bend": 2e-6},
             "betas": [0.5, -0.3, 0, 0, 0, 0, 0, 0, 0, 0]}]})
        type: GType = Field(..., description="garment type (GET /v1/types)")
        params: dict[str, float] = Params()
        material: dict[str, float] = Material()
        betas: list[float] | None = Betas()

    class Part(BaseModel):
        model_config = strict
        params: dict[str, float] = Params()
        material: dict[str, float] = Material()
        betas: list[float] | None = Betas()

    class InterpolateIn(BaseModel):
        model_config = strict
        type: GType
        a: Part
        b: Part
        steps: int = Field(5, ge=2, le=32)

    class RetargetIn(DesignIn):
        targets: list[list[float]] = Field(..., min_length=1, max_length=8, description="target bodies, each 10 coefficients",
                                           json_schema_extra={"items": {"minItems": 10, "maxItems": 10, "items": {
                                               "type": "number", "minimum": -bound, "maximum": bound}}})

    class BodyIn(BaseModel):
        model_config = strict
        betas: list[float] | None = Betas()

    try:
        import orjson

        def dumps(x) -> bytes:
            return orjson.dumps(x, option=orjson.OPT_SERIALIZE_NUMPY)
    except ImportError:  # pragma: no cover - orjson is in the serve extra
        def dumps(x) -> bytes:
            return json.dumps(x, separators=(",", ":")).encode()

    class FastJSON(JSONResponse):
        """JSON without FastAPI's per-item encoder walk (~40 ms for a mesh)."""

        def render(self, content) -> bytes:
            return dumps(content)

    def err(status: int, detail: str) -> JSONResponse:
        return JSONResponse({"detail": detail}, status_code=status)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError):
        parts = []
        for e in exc.errors()[:5]:
            loc = ".".join(str(x) for x in e.get("loc", ()) if x not in ("body", "query"))
            parts.append(f"{loc or 'request'}: {e.get('msg', 'invalid')}")
        return err(422, "; ".join(parts) or "invalid request")

    @app.exception_handler(NotServed)
    async def _not_served(request: Request, exc: NotServed):
        return err(404, str(exc))

    @app.exception_handler(Busy)
    async def _busy(request: Request, exc: Busy):
        return err(429, str(exc))

    @app.exception_handler(GarmentError)
    async def _bad(request: Request, exc: GarmentError):
        return err(422, str(exc).splitlines()[0][:500] if str(exc) else "invalid input")

    @app.exception_handler(HTTPException)
    async def _http(request: Request, exc: HTTPException):
        return err(exc.status_code, str(exc.detail))

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception):
        ref = uuid.uuid4().hex[:8]
        log.exception("garment serve: internal error %s on %s", ref, request.url.path)
        return err(500, f"internal error (reference {ref}); the server log has the details")

    def mesh_response(payload: dict, m: Loaded | None, fmt: str):
        if fmt == "glb":
            from garment_ops.drape.export import to_glb

            mesh = payload["mesh"]
            extras = {k: payload[k] for k in ("type", "params", "material", "betas", "model_version") if k in payload}
            data = to_glb(np.asarray(mesh["vertices"]), np.asarray(mesh["faces"]), np.asarray(mesh["uv"]),
                          name=payload.get("type", "garment"), extras=extras)
            return Response(data, media_type=MEDIA_GLB,
                            headers={"Content-Disposition": f'attachment; filename="{payload.get("type", "garment")}.glb"'})
        return FastJSON(payload)

    Format = Query("json", pattern="^(json|glb)$", description="json, or glb for binary glTF of the mesh")
    glb_doc = {"200": {"content": {"application/json": {}, MEDIA_GLB: {}}, "description": "the design and its mesh"}}

    @app.get("/healthz", tags=["ops"])
    def healthz():
        return {"status": "ok"}

    @app.get("/readyz", tags=["ops"])
    def readyz():
        r = service.ready()
        return r if r["ready"] else JSONResponse(r, status_code=503)

    @app.post("/v1/admin/reload", tags=["ops"])
    def reload():
        return {"models": service.models.reload(), "last_error": service.models.last_error}

    @app.get("/v1/types", tags=["design"])
    def types():
        return FastJSON(service.types())

    @app.post("/v1/body", tags=["design"])
    def body(req: BodyIn = Body(default_factory=BodyIn)):
        return FastJSON(service.body(req.betas))

    @app.post("/v1/drape", tags=["design"], responses=glb_doc)
    def drape(req: DesignIn, format: str = Format):
        out, m = service.drape(req.type, req.params, req.material, req.betas)
        return mesh_response(out, m, format)

    sketch_body = {"requestBody": {"required": True, "content": {
        "multipart/form-data": {"schema": {"type": "object", "required": ["image"], "properties": {
            "image": {"type": "string", "format": "binary", "description": "a PNG or JPEG drawing"}}}},
        "application/json": {"schema": {"type": "object", "required": ["image_base64"], "additionalProperties": False,
                                        "properties": {"image_base64": {"type": "string", "description": "PNG/JPEG bytes, base64"}}}},
    }}}

    async def read_capped(request: Request) -> bytes:
        limit = cfg.max_upload_bytes + 64 * 1024  # the multipart envelope on top of the image
        claimed = request.headers.get("content-length")
        try:
            claimed = None if claimed is None else int(claimed)
        except ValueError:
            raise HTTPException(400, "a malformed Content-Length header") from None
        too_big = f"the upload is {{}} MiB, more than the {cfg.max_upload_bytes / 2**20:g} MiB accepted"
        if claimed is not None and claimed > 8 * limit:
            raise HTTPException(413, too_big.format(f"{claimed / 2**20:.1f}"))
        chunks, n = [], 0
        async for c in request.stream():
            n += len(c)
            if n <= limit:
                chunks.append(c)
            elif n > 8 * limit:  # stop reading: the client may see the connection close
                raise HTTPException(413, too_big.format(f"more than {8 * limit / 2**20:.0f}"))
        if n > limit:  # read to the end (a moderate excess), so the client gets the answer cleanly
            raise HTTPException(413, too_big.format(f"{n / 2**20:.1f}"))
        return b"".join(chunks)

    async def image_bytes(request: Request) -> bytes:
        ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
        raw = await read_capped(request)
        if ctype == "application/json":
            try:
                doc = json.loads(raw)
            except (ValueError, UnicodeDecodeError):
                raise HTTPException(422, "the JSON body is not valid JSON") from None
            if not isinstance(doc, dict) or not isinstance(doc.get("image_base64"), str) or set(doc) != {"image_base64"}:
                raise HTTPException(422, 'the JSON body must be {"image_base64": "<PNG or JPEG, base64>"}')
            s = doc["image_base64"]
            if s.startswith("data:") and "," in s:
                s = s.split(",", 1)[1]
            try:
                return base64.b64decode(s, validate=True)
            except (ValueError, TypeError):
                raise HTTPException(422, "image_base64 is not valid base64") from None
        if ctype == "multipart/form-data":
            from starlette.requests import Request as StarletteRequest

            sent = False

            async def receive():
                nonlocal sent
                if sent:
                    return {"type": "http.disconnect"}
                sent = True
                return {"type": "http.request", "body": raw, "more_body": False}

            replay = StarletteRequest(request.scope, receive)
            try:
                form = await replay.form(max_files=1, max_fields=4, max_part_size=cfg.max_upload_bytes + 1024)
            except Exception as exc:  # noqa: BLE001 - malformed multipart: the client's fault
                raise HTTPException(422, f"malformed multipart body: {str(exc)[:200] or type(exc).__name__}") from None
            f = form.get("image")
            if f is None or isinstance(f, str):
                raise HTTPException(422, 'the multipart body needs a file field named "image"')
            return await f.read()
        raise HTTPException(415, "send the sketch as multipart/form-data (field image) or as JSON {image_base64}")

    @app.post("/v1/sketch", tags=["design"], openapi_extra=sketch_body, responses=glb_doc)
    async def sketch(request: Request, type: GType = Query(..., description="garment type"),
                     format: str = Format):
        service.models.get(type)
        data = await image_bytes(request)
        try:
            im = open_image_bytes(data, "the sketch", max_bytes=cfg.max_upload_bytes, max_pixels=cfg.max_upload_pixels)
        except SketchImageError as exc:
            return err(413 if "accepted" in str(exc) else 422, str(exc))
        out, m = await run_in_threadpool(service.sketch, type, im)
        return mesh_response(out, m, format)

    @app.post("/v1/interpolate", tags=["design"])
    def interpolate(req: InterpolateIn):
        return FastJSON(service.interpolate(req.type, req.a.model_dump(), req.b.model_dump(), req.steps))

    @app.post("/v1/retarget", tags=["design"])
    def retarget(req: RetargetIn):
        return FastJSON(service.retarget(req.type, req.params, req.material, req.betas, req.targets))

    @app.post("/v1/pattern", tags=["design"],
              responses={"200": {"content": {"application/json": {}, "image/svg+xml": {}, "application/dxf": {}}}})
    def pattern(req: DesignIn, format: str = Query("json", pattern="^(json|svg|dxf)$")):
        out = service.pattern(req.type, req.params, req.material, req.betas)
        if format == "svg":
            return Response(out["svg"], media_type="image/svg+xml")
        if format == "dxf":
            return Response(out["dxf"], media_type="application/dxf",
                            headers={"Content-Disposition": f'attachment; filename="{req.type}_pattern.dxf"'})
        return FastJSON(out)

    @app.post("/v1/simulate", tags=["simulation"], status_code=202)
    def simulate(req: DesignIn):
        return FastJSON(service.simulate(req.type, req.params, req.material, req.betas), status_code=202)

    @app.get("/v1/simulate/{job_id}", tags=["simulation"], responses=glb_doc)
    def simulation(job_id: str, format: str = Format):
        if not job_id.isalnum() or len(job_id) > 64:
            return err(404, f"no simulation {job_id[:64]!r}")
        st = service.simulation(job_id)
        if st is None:
            return err(404, f"no simulation {job_id!r} (ids are kept for the last 64 simulations)")
        if format == "glb":
            if st["status"] != "done":
                return err(409, f"simulation {job_id} is {st['status']}, there is no mesh yet")
            return mesh_response({**st["design"], "mesh": st["mesh"]}, None, "glb")
        return FastJSON(st)

    # ------------------------------------------------------------ the UI
    ui = Path(ui_dir or cfg.ui_dir or os.environ.get("GARMENT_UI_DIR") or DEFAULT_UI_DIR)

    @app.get("/", include_in_schema=False)
    def index():
        if (ui / "index.html").exists():
            return FileResponse(ui / "index.html", media_type="text/html")
        return HTMLResponse("<h1>garment-ops</h1><p>The web UI is not built: run <code>bash scripts/setup.sh</code> "
                            "(it builds dashboards/web with npm). The API is at <a href='docs'>/docs</a>.</p>")

    if ui.is_dir():
        from fastapi.staticfiles import StaticFiles

        for sub in ("assets", "static"):
            if (ui / sub).is_dir():
                app.mount(f"/{sub}", StaticFiles(directory=ui / sub), name=sub)

        @app.get("/{name}", include_in_schema=False)
        def top_file(name: str):
            p = (ui / name).resolve()
            if p.parent != ui.resolve() or not p.is_file():
                return err(404, f"no such page: /{name[:64]}")
            return FileResponse(p)

    return app


# ---------------------------------------------------------------- Ray Serve


def deployment_class():
    """The Serve ingress class (built on call: nothing of Ray at import)."""
    from ray import serve

    @serve.ingress()
    class GarmentService:
        def __init__(self, config: dict):
            self.service = DesignService(ServeConfig.from_dict(config))

        def __serve_build_asgi_app__(self):
            return make_app(self.service)

        def check_health(self):
            if not self.service.models.types:
                raise RuntimeError("no model loaded")

    return GarmentService


def build_app(args: dict):
    """The application builder (``serve run workflows.serve:build_app mlflow_uri=...``,
    ``import_path`` in cluster/serve.yaml). ``args``: :class:`ServeConfig` fields plus
    ``num_replicas`` (an int or "auto"), ``replica_cpus`` and ``max_ongoing_requests``."""
    from ray import serve

    a = dict(args or {})
    replicas = a.pop("num_replicas", 1)
    cpus = float(a.pop("replica_cpus", 0.0))
    ongoing = int(a.pop("max_ongoing_requests", 16))
    if isinstance(a.get("types"), str):
        a["types"] = [t for t in a["types"].split(",") if t]
    for k in ("reload_interval_s", "simulation_budget_s"):
        if k in a:
            a[k] = float(a[k])
    for k in ("max_upload_bytes", "max_upload_pixels", "max_simulations", "max_queued_simulations"):
        if k in a:
            a[k] = int(a[k])
    ServeConfig.from_dict(a)  # fail here, with the reason, rather than in a replica
    opts = {"name": "GarmentService", "max_ongoing_requests": ongoing, "ray_actor_options": {"num_cpus": cpus},
            "health_check_period_s": 10}
    if replicas == "auto":
        opts["autoscaling_config"] = {"min_replicas": 1, "max_replicas": 4, "target_ongoing_requests": 4}
    else:
        opts["num_replicas"] = int(replicas)
    return serve.deployment(deployment_class()).options(**opts).bind(a)


def add_serve_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mlflow-uri", help="MLflow tracking/registry URI (default: sqlite next to out/datasets)")
    p.add_argument("--alias", default="production", help="registry alias to serve (default production)")
    p.add_argument("--model", dest="model_dir", help="serve a model folder instead of the registry")
    p.add_argument("--types", help="comma-separated garment types (default: every registered one)")
    p.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1; 0.0.0.0 exposes it)")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--replicas", default="1", help="replicas of the service, or auto (default 1)")
    p.add_argument("--reload-interval", type=float, default=30.0, help="seconds between registry alias checks")
    p.add_argument("--address", help="a Ray cluster to deploy on (default: a local Ray)")
    p.add_argument("--num-cpus", type=int, help="CPUs of the local Ray (default: this machine's)")


def serve_from_args(args: argparse.Namespace, *, ready=None) -> int:
    """``garment serve``: start (or join) Ray, deploy the app on host:port, print the URL,
    run until interrupted, then shut the app down."""
    import socket

    from workflows import tracking as T

    uri = args.mlflow_uri
    if not uri and not args.model_dir:
        default = REPO / "out" / "datasets" / "mlflow.db"
        uri = "sqlite:///" + str(Path("out/datasets/mlflow.db").resolve() if Path("out/datasets").is_dir() else default)
    if uri:
        uri = T.resolve_uri(uri, "")
    if not (0 < args.port < 65536):
        raise GarmentError(f"--port {args.port} is not a port number")
    with socket.socket() as s:
        try:
            s.bind((args.host, args.port))
        except OSError as exc:
            raise GarmentError(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc}") from None
    app_args = {"mlflow_uri": uri if not args.model_dir else None, "alias": args.alias, "model_dir": args.model_dir,
                "types": args.types, "reload_interval_s": args.reload_interval,
                "num_replicas": args.replicas if args.replicas == "auto" else int(args.replicas)}
    # check the models before starting anything: a clear line, not a replica crash loop
    probe = ServeConfig.from_dict({k: v for k, v in app_args.items() if k != "num_replicas" and v is not None
                                   and not (k == "types" and isinstance(v, str))})
    if probe.model_dir:
        root = Path(probe.model_dir)
        if not (root / "model.json").exists() and not list(root.glob("*/model.json")):
            raise GarmentError(f"no model in {root} (expected model.json, or <type>/model.json folders)")
    elif probe.mlflow_uri:
        if probe.mlflow_uri.startswith("sqlite:///") and not Path(probe.mlflow_uri[len("sqlite:///"):]).is_file():
            raise GarmentError(f"no MLflow store at {probe.mlflow_uri[len('sqlite:///'):]} (train a model with "
                               "garment train first, or give --mlflow-uri of the store it logged to)")
        T.setup_uri(probe.mlflow_uri)
        have = T.registered_types(probe.mlflow_uri, probe.alias)
        if not have:
            raise GarmentError(f"no registered garment model has the alias {probe.alias!r} in {probe.mlflow_uri} "
                               "(train one with garment train, then promote it with garment retrain --promote TYPE=VERSION)")
    import ray
    from ray import serve

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    address = args.address or os.environ.get("RAY_ADDRESS")
    init = {"address": address} if address else {"num_cpus": args.num_cpus, "include_dashboard": False}
    ray.init(**init, log_to_driver=False, configure_logging=False)
    try:
        serve.start(http_options={"host": args.host, "port": args.port})
        t0 = time.monotonic()
        serve.run(build_app(app_args), name=APP_NAME, route_prefix="/")
        url = f"http://{args.host}:{args.port}/"
        print(f"garment serve: the designers' service is up at {url} (API docs {url}docs, "
              f"models {json.dumps(_ready_models(url))}) in {time.monotonic() - t0:.0f} s; Ctrl-C stops it", flush=True)
        if ready is not None:
            ready(url)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        print("garment serve: stopping", file=sys.stderr)
        return 0
    finally:
        try:
            serve.delete(APP_NAME)
            if not address:
                serve.shutdown()
        except Exception:  # noqa: BLE001 - Ray is going away anyway
            pass
        try:
            if not address:
                ray.kill(ray.get_actor(JOBS_ACTOR, namespace="garment"))
        except Exception:  # noqa: BLE001
            pass
        ray.shutdown()


def _ready_models(url: str) -> dict:
    import urllib.request

    try:
        with urllib.request.urlopen(url + "readyz", timeout=10) as r:
            return {t: v["version"] for t, v in json.loads(r.read())["models"].items()}
    except Exception:  # noqa: BLE001
        return {}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m workflows.serve", description=__doc__.splitlines()[0])
    add_serve_args(p)
    try:
        return serve_from_args(p.parse_args(argv))
    except GarmentError as exc:
        print(f"garment serve: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())


__all__ = ["DesignService", "ModelSet", "ServeConfig", "SimulationJobs", "build_app", "make_app", "main",
           "serve_from_args"]
