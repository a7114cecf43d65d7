"""What the endpoints do, in plain Python (no HTTP): models in, JSON-ready dicts out."""

import base64
import functools
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import ServeConfig
from .jobs import Busy, jobs_actor
from .models import Loaded, ModelSet, NoClassifier, NotServed

NOT_READ_FROM_SKETCH = {
    "betas": "a front sketch does not show the body: predicted at about the mean predictor's error",
    "material": "a front sketch does not show the fabric: predicted at about the mean predictor's error",
}
"""What a sketch query returns but cannot read from a sketch (garment evaluate: betas and
material from a sketch score like the training mean; R^2 <= 0.08 from HOG)."""


@dataclass
class SketchJob:
    """One sketch query between its stages (:meth:`DesignService.prepare_sketch` to
    :meth:`DesignService.finish_sketch`)."""

    t: str
    """The garment type (given, or the classifier's)."""
    m: Loaded
    """The model it is answered with (held from start to end, whatever swaps meanwhile)."""
    sketch: np.ndarray
    """(S, S) float32 in [0, 1], white = 1: the drawing as the model reads it."""
    framing: str
    """"canvas" or "fit"."""
    inferred: dict | None
    """What the type classifier said (None when the type was given)."""


class BatchStats:
    """How many network passes served how many sketches (``/readyz``'s ``sketch_batches``)."""

    def __init__(self):
        self._lock = threading.Lock()
        self.passes = 0
        self.sketches = 0
        self.largest = 0

    def count(self, n: int) -> None:
        with self._lock:
            self.passes += 1
            self.sketches += n
            self.largest = max(self.largest, n)

    def to_dict(self) -> dict:
        return {"passes": self.passes, "sketches": self.sketches, "largest": self.largest}


class DesignService:
    """What the endpoints do, in plain Python: models in, JSON-ready dicts out.

    Owns the :class:`~workflows.serve.models.ModelSet` (and its alias watch) and a handle
    on the simulation queue (:mod:`workflows.serve.jobs`, reached on first use)."""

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
        self._body_cache: dict[tuple, dict] = {}
        self.sketch_batches = BatchStats()
        from garment_ops.learn.contact import warm_up

        warm_up()  # warp and the contact kernel load now, not in the first drape request
        self.models.watch()

    def close(self) -> None:
        self.models.stop_watch()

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
        return {"ready": bool(st), "models": st, "type_classifier": self.models.classifier_status(),
                "last_check": self.models.last_check,
                "last_error": self.models.last_error, "swaps": self.models.swaps,
                "sketch_batches": self.sketch_batches.to_dict()}

    # ------------------------------------------------------------ designs
    def _design(self, t: str, params=None, material=None, betas=None):
        from garment_ops.learn.design import check_design

        m = self.models.get(t)  # unknown or unserved type first: 404
        return m, check_design(t, params, material, betas)

    def drape(self, t: str, params=None, material=None, betas=None) -> tuple[dict, Loaded]:
        from garment_ops.learn.design import mesh_payload

        m, d = self._design(t, params, material, betas)
        verts, contact = _on_body(m, m.model.from_params(d.params, d.material, d.betas), d.betas)
        return {**d.to_dict(), "model_version": m.version, "contact": contact,
                "mesh": mesh_payload(verts, m.faces, m.uv)}, m

    def sketch(self, t: str | None, image, fit: bool = False) -> tuple[dict, Loaded]:
        """``image``: a PIL image (already size-checked), read at the canvas's scale (the
        body window) unless ``fit``, which frames a scale-free drawing into the window.
        Without ``t`` the type classifier names the type (its most probable one; 404 when no
        model of that type is served) and the answer adds ``type_probabilities``.

        The three stages one after another: :meth:`prepare_sketch` (the drawing, per
        request), :meth:`infer_sketches` (HOG and the networks, batched across requests in
        the Serve replica) and :meth:`finish_sketch` (the answer)."""
        job = self.prepare_sketch(t, image, fit)
        pred = self.infer_sketches([job])[0]
        if isinstance(pred, Exception):
            raise pred
        return self.finish_sketch(job, pred), job.m

    def prepare_sketch(self, t: str | None, image, fit: bool = False) -> "SketchJob":
        """The per-request part before the networks: the type (given, or the classifier's)
        and the drawing normalised the way that type's model reads sketches."""
        from garment_ops.sketch import normalize_user_sketch

        inferred = None
        if t is None:
            c = self.models.classifier
            if c is None:
                raise NoClassifier(self.models.types)
            ccfg = c.model.sketch_config()
            sk = normalize_user_sketch(image, ccfg, max_side=2 * c.model.sketch_px, fit=fit)
            probs = c.model.probabilities(sk)
            t = max(probs, key=probs.get)
            if t not in self.models.types:
                raise NotServed(t, self.models.types, f"the type classifier reads the sketch as a {t} "
                                f"(p {probs[t]:.2f}), but ")
            inferred = {"type_inferred": True, "type_probabilities": probs, "type_classifier_version": c.version}
        m = self.models.get(t)
        cfg = m.model.sketch_config()
        if inferred is None:
            # strokes are found at twice the sketch's size at most: the output is redrawn at 1x
            sk = normalize_user_sketch(image, cfg, max_side=2 * m.model.sketch_px, fit=fit)
        else:
            m.model.check_sketches(c.model.identity, "the sketches the type classifier reads")
            if cfg != ccfg:  # same framing, other drawing settings: read it again the model's way
                sk = normalize_user_sketch(image, cfg, max_side=2 * m.model.sketch_px, fit=fit)
        framing = "fit" if (fit or cfg.framing == "fit") else "canvas"
        return SketchJob(t, m, sk, framing, inferred)

    def infer_sketches(self, jobs: list["SketchJob"]) -> list:
        """HOG and the networks for many prepared sketches at once: one pass per model
        (jobs holding the same :class:`Loaded`). Returns, in the order of ``jobs``, each
        one's ``Prediction`` or the exception that its own sketch raised: a pass that fails
        is run again one sketch at a time, so a bad sketch fails only itself."""
        out: list = [None] * len(jobs)
        groups: dict[int, list[int]] = {}
        for i, j in enumerate(jobs):
            groups.setdefault(id(j.m), []).append(i)
        for idx in groups.values():
            model = jobs[idx[0]].m.model
            try:
                preds = model.from_sketches(np.stack([jobs[i].sketch for i in idx]))
            except Exception:  # noqa: BLE001 - find whose sketch it was
                preds = []
                for i in idx:
                    try:
                        preds.append(model.from_sketches(jobs[i].sketch[None])[0])
                    except Exception as exc:  # noqa: BLE001 - that caller's error, re-raised there
                        preds.append(exc)
            for i, p in zip(idx, preds):
                out[i] = p
        self.sketch_batches.count(len(jobs))
        return out

    def finish_sketch(self, job: "SketchJob", pred) -> dict:
        """The answer of one sketch query from its ``Prediction``: the design clipped onto
        the box and checked, the normalised sketch as a PNG, the mesh."""
        from garment_ops.learn.design import check_design, mesh_payload
        from garment_ops.sketch.io import to_uint8

        t, m = job.t, job.m
        d = check_design(t, _clip_to_ranges(t, pred.params), _clip_to_ranges("material", pred.material),
                         np.clip(pred.betas, -_beta_bound(), _beta_bound()))
        verts, contact = _on_body(m, pred.verts, d.betas)
        return {**d.to_dict(), "model_version": m.version, "units": _units(t), "framing": job.framing,
                "contact": contact, "not_read_from_sketch": NOT_READ_FROM_SKETCH,
                **(job.inferred or {"type_inferred": False}),
                "sketch_png_base64": _png_base64(to_uint8(job.sketch)), "mesh": mesh_payload(verts, m.faces, m.uv)}

    def drape_sketch(self, t: str, params=None, material=None, betas=None) -> dict:
        """The design's predicted drape (exactly :meth:`drape`'s mesh) drawn as a front line
        sketch by the renderer that drew the model's training sketches, in its framing and
        size: what a sketch of this design looks like to the model (the UI's interpolation
        view shows one per end). Answers the design and ``sketch_png_base64`` (size x size
        PNG, grey, white = 255)."""
        from garment_ops.sketch import render_sketch
        from garment_ops.sketch.io import to_uint8

        out, m = self.drape(t, params, material, betas)
        cfg = m.model.sketch_config()
        img = render_sketch(np.asarray(out["mesh"]["vertices"], np.float64), np.asarray(m.faces), cfg)
        return {k: v for k, v in out.items() if k != "mesh"} | {
            "framing": cfg.framing, "size": int(cfg.size), "sketch_png_base64": _png_base64(to_uint8(img))}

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
        ends = {0: da.betas, len(ts) - 1: db.betas}
        for i, (tt, p) in enumerate(zip(ts, preds)):
            # the ends stand on A's and B's own bodies (what the designer gave, and what the
            # drape of A or B is resolved against); in between, on the body decoded there
            betas = ends.get(i, np.clip(p.betas, -_beta_bound(), _beta_bound()))
            dd = check_design(t, _clip_to_ranges(t, p.params), _clip_to_ranges("material", p.material), betas)
            verts, contact = _on_body(m, p.verts, dd.betas)
            out.append({"t": float(tt), **{k: v for k, v in dd.to_dict().items() if k != "type"},
                        "contact": contact, "mesh": mesh_payload(verts, m.faces, m.uv)})
        return {"type": t, "model_version": m.version, "steps": out}

    def retarget(self, t: str, params, material, betas, targets) -> dict:
        from garment_ops.learn.design import mesh_payload
        from garment_ops.learn.retarget import retarget

        m, d = self._design(t, params, material, betas)
        res = retarget(m.model, d.params, d.material, d.betas, np.asarray(targets, np.float64), resolution=m.resolution)
        results = []
        for r in res:
            verts, contact = _on_body(m, r.verts, r.betas)
            naive, naive_contact = _on_body(m, r.naive_verts, r.betas)
            results.append(
                {"betas": [float(x) for x in r.betas], "params": r.params, "material": r.material,
                 "style_distance": float(r.style_distance), "naive_style_distance": float(r.naive_style_distance),
                 "sewable": r.sewable, "iterations": int(r.iterations), "note": r.note,
                 "contact": contact, "naive_contact": naive_contact,
                 "mesh": mesh_payload(verts, m.faces, m.uv), "naive_mesh": mesh_payload(naive, m.faces, m.uv)})
        return {"type": t, "model_version": m.version, "source": d.to_dict(), "results": results}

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

    def silhouette(self, betas, t: str | None = None) -> dict:
        """The body's frontal silhouette in the sketch window (the mannequin of the canvas):
        polygons in pixels of the sketch image, see
        :func:`garment_ops.sketch.silhouette.silhouette_outline`. ``t``: frame it as that
        type's model reads sketches (its window and size); None: the default SketchConfig."""
        from garment_ops.body import make_body
        from garment_ops.body.model import validate_betas
        from garment_ops.sketch import SketchConfig
        from garment_ops.sketch.silhouette import silhouette_outline
        from garment_ops.sketch.strokes import window_transform

        b = validate_betas(np.zeros(10) if betas is None else betas)
        cfg = SketchConfig() if t is None else self.models.get(t).model.sketch_config()
        key = ("silhouette", tuple(np.round(b, 6)), cfg.size, tuple(cfg.window))
        hit = self._body_cache.get(key)
        if hit is None:
            body = make_body(b)
            s, _ = window_transform(cfg)
            hit = {"betas": [float(x) for x in b], "framing": cfg.framing, "size": int(cfg.size),
                   "window": [float(x) for x in cfg.window], "px_per_m": float(s),
                   "height_m": round(float(body.verts[:, 2].max()), 4),
                   "polygons": [np.round(p, 2).tolist() for p in silhouette_outline(body.verts, body.faces, cfg)]}
            if len(self._body_cache) > 32:
                self._body_cache.pop(next(iter(self._body_cache)))
            self._body_cache[key] = hit
        return hit

    # ------------------------------------------------------------ simulation hand-off
    def jobs(self):
        if self._jobs is None:
            self._jobs = jobs_actor(self.cfg.max_simulations, self.cfg.max_queued_simulations)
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


def _on_body(m: Loaded, verts: np.ndarray, betas) -> tuple[np.ndarray, dict]:
    """A predicted drape moved out of its body (:meth:`GarmentModel.resolve_contact`: no
    vertex left inside the simulator's collision surface) and what that did, as the
    response's ``contact`` field (vertices moved, deepest penetration before and after, mm)."""
    out, rep = m.model.resolve_contact(verts, betas)
    return out, rep.to_dict()


def _png_base64(img: np.ndarray) -> str:
    """(h, w) uint8 grey -> base64 of a lossless PNG (:func:`grey_png_bytes`; any other
    array through PIL)."""
    from garment_ops.sketch.io import grey_png_bytes

    if img.ndim == 2 and img.dtype == np.uint8:
        return base64.b64encode(grey_png_bytes(img)).decode("ascii")
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG", compress_level=1)
    return base64.b64encode(buf.getvalue()).decode("ascii")


@functools.lru_cache(maxsize=None)
def _specs(kind: str) -> tuple:
    """The ParamSpecs of a garment type's parameters, or of "material" (a few per query:
    built once per kind)."""
    from garment_ops.patterns import params as P
    from garment_ops.patterns.material import Material
    from garment_ops.patterns.sample import garment

    return tuple(P.specs(Material if kind == "material" else garment(kind).params_cls))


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
