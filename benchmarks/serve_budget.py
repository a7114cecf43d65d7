"""The time budget of one sketch query and of one drape query, part by part, for
``benchmarks/bench_serve.py --budget``.

Each part is timed on its own, in this process, on the same uploads the load test sends
(median milliseconds over the uploads, wall and this thread's CPU apart); then the whole
query three ways: the FastAPI app called in process (no socket), the same app behind
uvicorn alone (HTTP, no Ray), and the Ray Serve service (HTTP through Serve's proxy to the
replica). The differences name what HTTP, the app and the proxy hop cost.
"""

from __future__ import annotations

import asyncio
import http.client
import socket
import threading
import time
import urllib.parse

import numpy as np


_LOOP: asyncio.AbstractEventLoop | None = None


def _run(coro):
    """Run a coroutine on one event loop kept for the whole benchmark (``asyncio.run``
    would time a new loop each call, ~1 ms)."""
    global _LOOP
    if _LOOP is None:
        _LOOP = asyncio.new_event_loop()
    return _LOOP.run_until_complete(coro)


def _timed(fn, *args):
    """(result, wall ms, CPU ms of this thread)."""
    c0, t0 = time.thread_time(), time.perf_counter()
    out = fn(*args)
    return out, 1e3 * (time.perf_counter() - t0), 1e3 * (time.thread_time() - c0)


class Parts:
    """Per part name, the wall and CPU milliseconds of each repetition."""

    def __init__(self):
        self.wall: dict[str, list[float]] = {}
        self.cpu: dict[str, list[float]] = {}

    def run(self, name: str, fn, *args):
        out, w, c = _timed(fn, *args)
        self.wall.setdefault(name, []).append(w)
        self.cpu.setdefault(name, []).append(c)
        return out

    def rows(self) -> list[dict]:
        return [{"part": k, "wall_ms": float(np.median(v)), "cpu_ms": float(np.median(self.cpu[k]))}
                for k, v in self.wall.items()]


def _asgi_call(app, method: str, path: str, body: bytes, ctype: str) -> tuple[int, bytes]:
    """One request to an ASGI app in this process (no socket): status and body."""
    path, _, query = path.partition("?")
    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": method, "scheme": "http",
             "path": path, "raw_path": path.encode(), "query_string": query.encode(), "root_path": "",
             "headers": [(b"content-type", ctype.encode()), (b"content-length", str(len(body)).encode()),
                         (b"host", b"127.0.0.1")], "client": ("127.0.0.1", 1), "server": ("127.0.0.1", 80)}
    sent, status, chunks = False, [0], []

    async def receive():
        nonlocal sent
        if sent:
            await asyncio.sleep(3600)
        sent = True
        return {"type": "http.request", "body": body, "more_body": False}

    async def send(msg):
        if msg["type"] == "http.response.start":
            status[0] = msg["status"]
        elif msg["type"] == "http.response.body":
            chunks.append(msg.get("body", b""))

    _run(app(scope, receive, send))
    return status[0], b"".join(chunks)


def _parse_multipart(body: bytes, ctype: str) -> bytes:
    """The upload's image bytes, parsed by Starlette's form parser as the app does."""
    from starlette.requests import Request

    async def go():
        sent = False

        async def receive():
            nonlocal sent
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}

        req = Request({"type": "http", "method": "POST", "headers": [(b"content-type", ctype.encode())]}, receive)
        form = await req.form(max_files=1, max_fields=4)
        return await form["image"].read()

    return _run(go())


def sequential_p50(url: str, reqs: list, n: int) -> float:
    """Median ms of ``n`` requests sent one after another on one keep-alive connection,
    after each request of ``reqs`` once unmeasured: the service then holds what the
    in-process figures had already built (a drape's body surface, cached per body shape),
    so the difference is HTTP and the hop, not a cache miss on the other side."""
    u = urllib.parse.urlparse(url)
    conn = http.client.HTTPConnection(u.hostname, u.port, timeout=60)
    lat = []
    warm = len(reqs)
    for i in range(n + warm):
        method, path, body, ctype = reqs[i % len(reqs)]
        t0 = time.perf_counter()
        conn.request(method, path, body=body, headers={"Content-Type": ctype})
        r = conn.getresponse()
        r.read()
        if r.status != 200:
            raise SystemExit(f"{path}: HTTP {r.status}")
        if i >= warm:
            lat.append(1e3 * (time.perf_counter() - t0))
    conn.close()
    return float(np.median(lat))


def uvicorn_app(app) -> tuple[str, callable]:
    """The app behind uvicorn alone in a thread on a free loopback port: (URL, stop)."""
    import uvicorn

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", access_log=False))
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    t0 = time.monotonic()
    while not server.started and time.monotonic() - t0 < 30:
        time.sleep(0.05)

    def stop():
        server.should_exit = True
        th.join(10)

    return f"http://127.0.0.1:{port}/", stop


def sketch_parts(service, garment_type: str, uploads: list[tuple[bytes, str]], repeats: int = 2) -> list[dict]:
    """Each part of ``POST /v1/sketch?type=T`` on each upload (multipart bodies)."""
    from garment_ops.learn.design import check_design, mesh_payload
    from garment_ops.sketch import normalize_user_sketch
    from garment_ops.sketch.io import open_image_bytes, to_uint8
    from workflows.serve import service as S

    dumps = _dumps()
    m = service.models.get(garment_type)
    model, cfg = m.model, m.model.sketch_config()
    parts = Parts()
    for _ in range(repeats):
        for body, ctype in uploads:
            data = parts.run("upload parsing (multipart)", _parse_multipart, body, ctype)
            im = parts.run("PNG decode (open_image_bytes)", lambda d: open_image_bytes(d, "the sketch"), data)
            sk = parts.run("normalize_user_sketch", lambda: normalize_user_sketch(im, cfg, max_side=2 * model.sketch_px))
            x = parts.run("HOG (model.sketch_inputs)", model.sketch_inputs, sk)
            pred = parts.run("networks (encode + decode)", lambda: model.decode(model.encode_features(x))[0])
            d = parts.run("check_design (+ clip to ranges)", lambda: check_design(
                garment_type, S._clip_to_ranges(garment_type, pred.params), S._clip_to_ranges("material", pred.material),
                np.clip(pred.betas, -S._beta_bound(), S._beta_bound())))
            verts, _ = parts.run("contact (resolved on the body)", model.resolve_contact, pred.verts, d.betas)
            mesh = parts.run("mesh_payload", mesh_payload, verts, m.faces, m.uv)
            png = parts.run("sketch PNG base64", lambda: S._png_base64(to_uint8(sk)))
            out = {**d.to_dict(), "sketch_png_base64": png, "mesh": mesh}
            parts.run("JSON serialisation (orjson)", dumps, out)
    return parts.rows()


def drape_parts(service, bodies: list[bytes], repeats: int = 2) -> list[dict]:
    """Each part of ``POST /v1/drape`` on each design (JSON bodies)."""
    import json

    from garment_ops.learn.design import check_design, mesh_payload

    dumps = _dumps()
    parts = Parts()
    for _ in range(repeats):
        for raw in bodies:
            req = parts.run("request JSON parse", json.loads, raw)
            m = service.models.get(req["type"])
            d = parts.run("check_design", check_design, req["type"], req["params"], req.get("material"), req.get("betas"))
            verts = parts.run("network (from_params)", m.model.from_params, d.params, d.material, d.betas)
            verts, _ = parts.run("contact (resolved on the body)", m.model.resolve_contact, verts, d.betas)
            mesh = parts.run("mesh_payload", mesh_payload, verts, m.faces, m.uv)
            parts.run("JSON serialisation (orjson)", dumps, {**d.to_dict(), "model_version": m.version, "mesh": mesh})
    return parts.rows()


def whole(app, reqs: list, n: int, call) -> dict:
    """The whole query in process: ``call(i)`` (the service's own method for request i
    modulo len(reqs)) + orjson of its answer, and request i through the ASGI app."""
    dumps = _dumps()
    walls, cpus, asgi = [], [], []
    for i in range(len(reqs)):  # unmeasured: what the service caches per request (a body's surface) is built
        call(i)
    for i in range(n):
        _, w, c = _timed(lambda: dumps(call(i % len(reqs))))
        walls.append(w)
        cpus.append(c)
    for i in range(n):
        method, path, body, ctype = reqs[i % len(reqs)]
        t0 = time.perf_counter()
        st, _ = _asgi_call(app, method, path, body, ctype)
        asgi.append(1e3 * (time.perf_counter() - t0))
        if st != 200:
            raise SystemExit(f"{path}: {st} from the app in process")
    return {"service_wall_ms": float(np.median(walls)), "service_cpu_ms": float(np.median(cpus)),
            "asgi_ms": float(np.median(asgi))}


def _dumps():
    import orjson

    return lambda x: orjson.dumps(x, option=orjson.OPT_SERIALIZE_NUMPY)


def print_budget(title: str, parts: list[dict], totals: dict) -> None:
    print(f"\n{title}")
    print(f"  {'part':<36} {'wall ms':>8} {'CPU ms':>8}")
    for r in parts:
        print(f"  {r['part']:<36} {r['wall_ms']:8.2f} {r['cpu_ms']:8.2f}")
    print(f"  {'sum of the parts':<36} {sum(r['wall_ms'] for r in parts):8.2f} {sum(r['cpu_ms'] for r in parts):8.2f}")
    for k, v in totals.items():
        print(f"  {k:<36} {v:8.2f}")
