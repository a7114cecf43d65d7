"""The HTTP app: routes, pydantic request models and error mapping over a
:class:`~workflows.serve.service.DesignService`, plus the web UI's files. Testable without
Ray: FastAPI's TestClient on ``make_app(service)``."""

import base64
import json
import logging
import os
import uuid
from pathlib import Path

import numpy as np

from garment_ops.errors import GarmentError

from .config import ADMIN_TOKEN_ENV, DEFAULT_UI_DIR
from .jobs import Busy
from .models import Loaded, NoClassifier, NotServed
from .service import DesignService

log = logging.getLogger("garment.serve")

MEDIA_GLB = "model/gltf-binary"


def is_loopback(host: str | None) -> bool:
    """Whether a bind address or a client address is this machine's loopback (127/8, ::1, localhost)."""
    import ipaddress

    if not host:
        return False
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def admin_denied(token: str | None, authorization: str | None, client: str | None) -> tuple[int, str] | None:
    """None if an admin call may go on, else (status, one-line reason): with a token, the
    ``Authorization: Bearer`` header must carry it (401 otherwise); without one, the client
    must be on loopback (403 otherwise)."""
    import hmac

    if token:
        scheme, _, given = (authorization or "").partition(" ")
        if scheme.lower() != "bearer" or not hmac.compare_digest(given.strip().encode(), token.encode()):
            return 401, (f"the admin call needs the service's admin token: send 'Authorization: Bearer <token>' "
                         f"(the token garment serve printed, or its --admin-token / {ADMIN_TOKEN_ENV})")
        return None
    if not is_loopback(client):
        return 403, (f"no admin token is set, so the admin call is open to loopback clients only; start the "
                     f"service with --admin-token or {ADMIN_TOKEN_ENV} to call it from elsewhere")
    return None


def make_app(service: DesignService, ui_dir: str | Path | None = None, sketch_infer=None):
    """The FastAPI app over a :class:`DesignService` (what the Serve ingress serves).

    ``sketch_infer``: an async callable, prepared ``SketchJob`` -> its ``Prediction``, that
    batches the networks across concurrent sketch queries (the Serve ingress passes its
    ``@serve.batch`` method); None: each query runs them alone, in a worker thread."""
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
            extras = {k: payload[k] for k in ("type", "type_probabilities", "params", "material", "betas", "model_version") if k in payload}
            data = to_glb(np.asarray(mesh["vertices"]), np.asarray(mesh["faces"]), np.asarray(mesh["uv"]),
                          name=payload.get("type", "garment"), extras=extras)
            return Response(data, media_type=MEDIA_GLB,
                            headers={"Content-Disposition": f'attachment; filename="{payload.get("type", "garment")}.glb"'})
        return FastJSON(payload)

    Format = Query("json", pattern="^(json|glb)$", description="json, or glb for binary glTF of the mesh")
    glb_doc = {"200": {"content": {"application/json": {}, MEDIA_GLB: {}}, "description": "the design and its mesh"}}

    # Handlers that answer in a few ms of CPU are ``async def``: FastAPI runs them on the
    # event loop. A plain ``def`` goes to a worker thread and back (anyio), which costs
    # ~3-4 ms of CPU per request on a busy 2-core machine; the slow ones (the sketch's
    # networks, interpolate, retarget, pattern, simulate) keep their threads.
    @app.get("/healthz", tags=["ops"])
    async def healthz():
        return {"status": "ok"}

    @app.get("/readyz", tags=["ops"])
    async def readyz():
        r = {**service.ready(), "replica_pid": os.getpid()}  # which process answers (the fault tests kill it)
        return r if r["ready"] else JSONResponse(r, status_code=503)

    admin_token = cfg.admin_token or os.environ.get(ADMIN_TOKEN_ENV) or None

    @app.post("/v1/admin/reload", tags=["ops"], responses={"401": {"description": "the admin token is missing or wrong"},
                                                           "403": {"description": "no token set: loopback clients only"}})
    def reload(request: Request):
        """Check the registry alias now and swap moved models in. With an admin token set
        (``garment serve --admin-token``, ``GARMENT_ADMIN_TOKEN``) it needs
        ``Authorization: Bearer <token>``; without one only loopback clients may call it."""
        denied = admin_denied(admin_token, request.headers.get("authorization"),
                              request.client.host if request.client else None)
        if denied:
            return err(*denied)
        return {"models": service.models.reload(), "last_error": service.models.last_error}

    @app.get("/v1/types", tags=["design"])
    def types():
        return FastJSON(service.types())

    @app.post("/v1/body", tags=["design"])
    def body(req: BodyIn = Body(default_factory=BodyIn)):
        return FastJSON(service.body(req.betas))

    @app.get("/v1/body/silhouette", tags=["design"])
    def silhouette(betas: str | None = Query(None, max_length=400, description=(
                       f"10 body-shape coefficients, comma-separated, each within +-{bound:g} (none: the mean body)")),
                   type: GType | None = Query(None, description="frame it as this type's model reads sketches "
                                              "(none: the default sketch window)")):
        """The body seen from the front in the sketch window (the mannequin under the UI's canvas):
        polygons of (col, row) pixels of a ``size`` px sketch image, even-odd filled."""
        b = None
        if betas is not None:
            try:
                b = [float(x) for x in betas.split(",")]
            except ValueError:
                raise HTTPException(422, "betas: 10 comma-separated numbers, e.g. 0.5,0,0,0,0,0,0,0,0,0") from None
        return FastJSON(service.silhouette(b, type))

    @app.post("/v1/drape", tags=["design"], responses=glb_doc)
    async def drape(req: DesignIn, format: str = Format):  # ~3 ms of CPU on a body seen before: on the loop
        out, m = service.drape(req.type, req.params, req.material, req.betas)
        return mesh_response(out, m, format)

    @app.post("/v1/drape/sketch", tags=["design"])
    def drape_sketch(req: DesignIn):
        """The predicted drape drawn as a front line sketch (the renderer of the training
        sketches, the model's framing): ``sketch_png_base64`` beside the design."""
        return FastJSON(service.drape_sketch(req.type, req.params, req.material, req.betas))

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
    async def sketch(request: Request, type: GType | None = Query(None, description="garment type (none: the type "
                                                                  "classifier reads it from the sketch and answers "
                                                                  "type_inferred and type_probabilities)"),
                     fit: bool = Query(False, description="frame a scale-free drawing into the body window (by "
                                       "default the image is read at the canvas's scale: the body window)"),
                     format: str = Format):
        if type is not None:
            service.models.get(type)
        elif service.models.classifier is None:
            raise NoClassifier(service.models.types)
        data = await image_bytes(request)
        try:
            im = open_image_bytes(data, "the sketch", max_bytes=cfg.max_upload_bytes, max_pixels=cfg.max_upload_pixels)
        except SketchImageError as exc:
            return err(413 if "accepted" in str(exc) else 422, str(exc))
        job = await run_in_threadpool(service.prepare_sketch, type, im, fit)
        if sketch_infer is None:
            pred = (await run_in_threadpool(service.infer_sketches, [job]))[0]
            if isinstance(pred, Exception):
                raise pred
        else:
            pred = await sketch_infer(job)
        out = await run_in_threadpool(service.finish_sketch, job, pred)
        return mesh_response(out, job.m, format)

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
