"""Load test of the designers' service over loopback: N concurrent clients for T seconds per
endpoint; requests/s, p50 / p99 latency and errors.

    .venv/bin/python benchmarks/bench_serve.py --url http://127.0.0.1:8000/            # a running service
    .venv/bin/python benchmarks/bench_serve.py --mlflow-uri sqlite:////abs/mlflow.db   # starts garment serve
    .venv/bin/python benchmarks/bench_serve.py --mlflow-uri ... --alias candidate --budget  # the time budget
    .venv/bin/python benchmarks/bench_serve.py --mlflow-uri ... --baseline main  # REV's service beside this one's

``drape`` designs stand on 8 bodies seen again and again (the body's collision surface is
built once per body); ``drape-newbody`` sends a new body each time (~15 ms of CPU more: the
body and its surface). With ``--baseline REV`` both services are up and take turns within
each row, and each row prints its ratios current / baseline.

Sketch uploads are distinct drawings (the store's drapes drawn at 512 px, as a canvas would
send them), so nothing is answered from a cache. With ``--mlflow-uri`` the same models are
also loaded in this process: the table then starts with the CPU ms of one sketch query in
process, and every run times one scikit-image HOG of a 224 px sketch (the unit of issue 21's
targets). ``--budget`` prints what each part of one sketch and one drape query costs, in
process and over HTTP (:mod:`serve_budget`). Targets (issue 21, 2-core machine): sketch
<= 10 ms CPU in process, one client p50 <= 3 HOG, 8 clients p50 <= 100 ms and p99 <= 300 ms;
drape one client p50 <= 1 HOG, 8 clients >= 119 requests/s; no errors.
"""

from __future__ import annotations

import argparse
import http.client
import io
import itertools
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import urllib.request
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_STORE = REPO.parent / "shared" / "datasets" / "train-v1.zarr"
ROUNDS = 5
"""With --baseline, each row's seconds are cut into this many turns of each service."""
BODIES_SEEN = 8
"""The drape load's designs stand on this many bodies (a designer varies the garment on a few
bodies): each body's collision surface is built once (garment_ops.learn.contact caches 32).
``drape-newbody`` sends a body never seen before with every request instead."""


def sketches(store: str, garment_type: str, n: int, size: int = 512) -> list[bytes]:
    """n PNG uploads: drapes of the store drawn at ``size`` px (black strokes on white)."""
    from PIL import Image

    from garment_ops.learn.data import index_store, read_samples
    from garment_ops.patterns.sample import template
    from garment_ops.sketch import SketchConfig, render_sketch
    from garment_ops.sketch.io import to_uint8

    idx = index_store(store, garment_type)
    s = read_samples(store, garment_type, idx.part("all")[:n], sketches=False)
    faces = np.asarray(template(garment_type, idx.attrs.get("resolution", "coarse")).faces)
    out = []
    for v in s.verts:
        buf = io.BytesIO()
        Image.fromarray(to_uint8(render_sketch(v, faces, SketchConfig(size=size)))).save(buf, format="PNG")
        out.append(buf.getvalue())
    return out


def multipart(content: bytes) -> tuple[bytes, str]:
    b = "----benchboundary"
    return ((f"--{b}\r\nContent-Disposition: form-data; name=\"image\"; filename=\"s.png\"\r\n"
             "Content-Type: image/png\r\n\r\n").encode() + content + f"\r\n--{b}--\r\n".encode(),
            f"multipart/form-data; boundary={b}")


def load(url: str, make_request, clients: int, seconds: float) -> dict:
    """``clients`` threads, each with its own keep-alive connection, for ``seconds``."""
    u = urllib.parse.urlparse(url)
    lat, errors, lock = [], [], threading.Lock()
    t_end = time.perf_counter() + seconds

    def worker(k: int):
        conn = http.client.HTTPConnection(u.hostname, u.port, timeout=60)
        i = k
        while time.perf_counter() < t_end:
            method, path, body, ctype = make_request(i)
            i += clients
            t0 = time.perf_counter()
            try:
                conn.request(method, path, body=body, headers={"Content-Type": ctype} if ctype else {})
                r = conn.getresponse()
                r.read()
                ok = r.status == 200
            except (OSError, http.client.HTTPException) as exc:
                ok = False
                conn.close()
                conn = http.client.HTTPConnection(u.hostname, u.port, timeout=60)
                r = exc
            dt = time.perf_counter() - t0
            with lock:
                (lat if ok else errors).append(dt if ok else str(getattr(r, "status", r)))
        conn.close()

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(clients)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    return {**summary(lat, errors, wall), "_raw": (lat, errors, wall)}


def summary(lat: list, errors: list, wall: float) -> dict:
    """Requests/s, p50 / p99 ms and errors of latencies ``lat`` (s) over ``wall`` s."""
    a = np.array(lat) * 1000 if lat else np.array([np.nan])
    return {"requests": len(lat) + len(errors), "rps": len(lat) / wall, "p50_ms": float(np.percentile(a, 50)),
            "p99_ms": float(np.percentile(a, 99)), "errors": len(errors), "error_kinds": sorted(set(errors))[:5]}


def skimage_hog_ms(repeats: int = 30) -> float:
    """Median ms of one ``skimage.feature.hog`` of a 224 px sketch (the issue's unit of time)."""
    from garment_ops.sketch import SketchConfig, render_sketch
    from garment_ops.sketch.hog import hog_descriptor_skimage
    from garment_ops.sketch.shapes import skirt

    v, f = skirt(seed=0)
    img = render_sketch(v, f, SketchConfig(size=224, framing="fit"))
    hog_descriptor_skimage(img)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        hog_descriptor_skimage(img)
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def local_service(uri: str, alias: str, garment_type: str):
    """The service's models loaded in this process (no Ray, no alias watch)."""
    from workflows.serve.config import ServeConfig
    from workflows.serve.service import DesignService

    return DesignService(ServeConfig.from_dict({"mlflow_uri": uri, "alias": alias, "types": [garment_type],
                                                "reload_interval_s": 0.0}))


def in_process_sketch_ms(service, garment_type: str, pngs: list[bytes]) -> tuple[float, float]:
    """Median (CPU ms, wall ms) of one whole sketch query in this process: decode, the
    service's ``sketch`` and the JSON of its answer."""
    import orjson

    from garment_ops.sketch.io import open_image_bytes

    cpu, wall = [], []
    for k in range(len(pngs) + 2):
        png = pngs[k % len(pngs)]
        c0, t0 = time.thread_time(), time.perf_counter()
        out, _ = service.sketch(garment_type, open_image_bytes(png, "the sketch"))
        orjson.dumps(out, option=orjson.OPT_SERIALIZE_NUMPY)
        if k >= 2:
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(cpu)), 1e3 * float(np.median(wall))


def start_service(uri: str, port: int, replicas: str = "1", alias: str = "production",
                  src: Path = REPO) -> tuple[subprocess.Popen, str]:
    """``garment serve`` of the source tree ``src`` (this checkout, or a baseline's) on ``port``."""
    tmp = tempfile.mkdtemp(prefix="gbench", dir="/tmp")
    env = {**os.environ, "TMPDIR": tmp, "RAY_TMPDIR": tmp, "RAY_USAGE_STATS_ENABLED": "0", "PYTHONPATH": str(src)}
    env.pop("RAY_ADDRESS", None)
    proc = subprocess.Popen([sys.executable, "-m", "garment_ops.cli", "serve", "--mlflow-uri", uri, "--port", str(port),
                             "--replicas", replicas, "--alias", alias], cwd=str(src),
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    url = f"http://127.0.0.1:{port}/"
    t0 = time.monotonic()
    while time.monotonic() - t0 < 300:
        try:
            with urllib.request.urlopen(url + "readyz", timeout=5):
                return proc, url
        except OSError:
            if proc.poll() is not None:
                break
            time.sleep(1)
    os.killpg(proc.pid, signal.SIGKILL)
    shutil.rmtree(tmp, ignore_errors=True)
    raise SystemExit("garment serve did not come up")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--url", help="a running service")
    p.add_argument("--mlflow-uri", help="start garment serve on this registry instead")
    p.add_argument("--port", type=int, default=8011)
    p.add_argument("--replicas", default="1", help="replicas of the service it starts (with --mlflow-uri)")
    p.add_argument("--type", default="skirt")
    p.add_argument("--store", default=str(DEFAULT_STORE), help="drapes to draw the sketch uploads from")
    p.add_argument("--clients", default="1,8", help="comma-separated client counts")
    p.add_argument("--seconds", type=float, default=15.0)
    p.add_argument("--endpoints", default="drape,sketch,body,interpolate", help="comma-separated, of drape, drape-newbody, sketch, body, interpolate")
    p.add_argument("--alias", default="production", help="registry alias of the models (with --mlflow-uri)")
    p.add_argument("--budget", action="store_true", help="the time budget of one sketch and one drape query, part by part")
    p.add_argument("--baseline", metavar="REV", help="also serve git revision REV (port + 1) and run each row on it "
                   "first, right before this checkout's (needs --mlflow-uri)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--soak", action="store_true", help="the soak instead of the table: mixed traffic, a replica "
                   "kill and a model swap (needs --mlflow-uri sqlite:////...: it serves a copy of that store)")
    a = p.parse_args(argv)
    if a.soak:
        from bench_soak import soak_from_args

        return soak_from_args(a, start_service, sketches, multipart)
    if a.baseline and not a.mlflow_uri:
        p.error("--baseline starts both services: give --mlflow-uri")
    import contextlib

    import baseline as BL  # beside this file: the script's folder is on sys.path

    procs = []
    with contextlib.ExitStack() as stack:
        base = BL.enter(stack, a.baseline)
        try:
            if not a.url:
                if not a.mlflow_uri:
                    p.error("give --url of a running service or --mlflow-uri to start one")
                proc, a.url = start_service(a.mlflow_uri, a.port, a.replicas, a.alias)
                procs.append(proc)
            url = a.url if a.url.endswith("/") else a.url + "/"
            if a.budget:
                if not a.mlflow_uri:
                    p.error("--budget loads the models in process too: give --mlflow-uri (and --alias)")
                return budget(a, url)
            targets = [("", url)]
            if base is not None:
                bproc, burl = start_service(a.mlflow_uri, a.port + 1, a.replicas, a.alias, src=base[0])
                procs.append(bproc)
                targets = [(f"base {base[1]}", burl), ("current", url)]
            return table(a, targets)
        finally:
            for proc in procs:
                os.killpg(proc.pid, signal.SIGTERM)
            for proc in procs:
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)


def table(a, targets: list[tuple[str, str]]) -> int:
    """The load table: each endpoint and client count on each service in turn (a baseline's
    row right before the current one's, so both see the machine alike)."""
    url = targets[-1][1]
    types = json.loads(urllib.request.urlopen(url + "v1/types", timeout=30).read())["types"][a.type]["params"]
    rng = random.Random(0)
    bodies_seen = [[rng.uniform(-1, 1) for _ in range(10)] for _ in range(BODIES_SEEN)]
    parts = [{"params": {s["name"]: rng.uniform(s["low"], s["high"]) for s in types},
              "betas": bodies_seen[i % BODIES_SEEN]} for i in range(64)]
    designs = [json.dumps({"type": a.type, **d}).encode() for d in parts]

    fresh = itertools.count()

    def new_body(i: int) -> bytes:  # a body no request had before (drape-newbody), whichever service
        r = random.Random(1_000_003 * next(fresh) + 7)
        return json.dumps({"type": a.type, "params": parts[i % 64]["params"],
                           "betas": [r.uniform(-1, 1) for _ in range(10)]}).encode()

    interp = [json.dumps({"type": a.type, "a": parts[i], "b": parts[i + 1], "steps": 8}).encode()
              for i in range(0, 62, 2)]
    pngs = sketches(a.store, a.type, 32)
    uploads = [multipart(png) for png in pngs]
    bodies = [json.dumps({"betas": [rng.uniform(-1, 1) for _ in range(10)]}).encode() for _ in range(8)]
    make = {
        "drape": lambda i: ("POST", "/v1/drape", designs[i % len(designs)], "application/json"),
        "drape-newbody": lambda i: ("POST", "/v1/drape", new_body(i), "application/json"),
        "sketch": lambda i: ("POST", f"/v1/sketch?type={a.type}", *uploads[i % len(uploads)]),
        "body": lambda i: ("POST", "/v1/body", bodies[i % len(bodies)], "application/json"),
        "interpolate": lambda i: ("POST", "/v1/interpolate", interp[i % len(interp)], "application/json"),
    }
    path = {"drape-newbody": "drape (new body)"}
    for ep in a.endpoints.split(","):
        if ep not in make:
            raise SystemExit(f"--endpoints: no endpoint {ep!r} (one of {', '.join(make)})")
    rows = []
    hog_ms = skimage_hog_ms()
    head = {"skimage_hog_224_ms": hog_ms}
    if a.mlflow_uri:
        svc = local_service(a.mlflow_uri, a.alias, a.type)
        head["sketch_in_process_cpu_ms"], head["sketch_in_process_wall_ms"] = in_process_sketch_ms(
            svc, a.type, pngs[:16])
        svc.close()
    if not a.json:
        print(f"one scikit-image HOG of a 224 px sketch: {hog_ms:.2f} ms"
              + (f"; one sketch query in process: {head['sketch_in_process_cpu_ms']:.1f} ms CPU "
                 f"({head['sketch_in_process_wall_ms']:.1f} ms wall)" if "sketch_in_process_cpu_ms" in head else ""),
              flush=True)
    for ep in a.endpoints.split(","):
        for c in (int(x) for x in a.clients.split(",")):
            ref = None
            for label, u in targets:
                load(u, make[ep], c, min(3.0, a.seconds))  # warm-up
            # the services take turns in ROUNDS slices of the row's time, so that the machine's
            # speed, which drifts by 2x within a minute here, weighs on each alike
            raw = {label: ([], [], 0.0) for label, _ in targets}
            hogs = []
            rounds = ROUNDS if len(targets) > 1 else 1
            for _ in range(rounds):
                hogs.append(skimage_hog_ms(10))  # the unit of the row, timed within it
                for label, u in targets:
                    lat, errs, w = load(u, make[ep], c, a.seconds / rounds)["_raw"]
                    raw[label] = (raw[label][0] + lat, raw[label][1] + errs, raw[label][2] + w)
            hog = float(np.median(hogs))
            for label, u in targets:
                r = summary(*raw[label])
                rows.append({"endpoint": f"/v1/{path.get(ep, ep)}", "service": label, "clients": c, **r,
                             "hog_ms": hog, "p50_in_hog": r["p50_ms"] / hog})
                if not a.json:
                    vs = "" if ref is None else (f"  x{r['p50_ms'] / ref['p50_ms']:.2f} p50, "
                                                 f"x{r['rps'] / max(ref['rps'], 1e-9):.2f} req/s")
                    print(f"{rows[-1]['endpoint']:<24} {label:<14} {c:>3} clients  {r['requests']:>6} requests  "
                          f"{r['rps']:7.1f} req/s  p50 {r['p50_ms']:7.1f} ms ({r['p50_ms'] / hog:4.1f} HOG of {hog:4.1f} ms)  "
                          f"p99 {r['p99_ms']:7.1f} ms  errors {r['errors']}" + (f" {r['error_kinds']}" if r["errors"] else "")
                          + vs, flush=True)
                ref = ref or r
    if a.json:
        print(json.dumps({"url": url, "seconds": a.seconds, **head, "rows": rows}, indent=1))
    return 0


def budget(a, url: str) -> int:
    """``--budget``: each part of one sketch and one drape query, then the whole query in
    process, through the app in process, behind uvicorn alone and through Ray Serve."""
    import random

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import serve_budget as B

    from workflows.serve.app import make_app

    hog_ms = skimage_hog_ms()
    svc = local_service(a.mlflow_uri, a.alias, a.type)
    pngs = sketches(a.store, a.type, 16)
    uploads = [multipart(png) for png in pngs]
    rng = random.Random(0)
    types = svc.types()["types"][a.type]["params"]
    designs = [json.dumps({"type": a.type, "params": {s["name"]: rng.uniform(s["low"], s["high"]) for s in types},
                           "betas": [rng.uniform(-1, 1) for _ in range(10)]}).encode() for _ in range(16)]
    sk_reqs = [("POST", f"/v1/sketch?type={a.type}", body, ctype) for body, ctype in uploads]
    dr_reqs = [("POST", "/v1/drape", d, "application/json") for d in designs]
    app = make_app(svc)
    n = 24
    from garment_ops.sketch.io import open_image_bytes

    sk_whole = B.whole(app, sk_reqs, n, lambda i: svc.sketch(a.type, open_image_bytes(pngs[i], "the sketch"))[0])
    dr_whole = B.whole(app, dr_reqs, n, lambda i: svc.drape(**_design_args(designs[i]))[0])
    local_url, stop = B.uvicorn_app(app)
    try:
        http = {k: {"uvicorn alone (HTTP, no Ray)": B.sequential_p50(local_url, reqs, n),
                    "Ray Serve (HTTP, proxy + replica)": B.sequential_p50(url, reqs, n)}
                for k, reqs in (("sketch", sk_reqs), ("drape", dr_reqs))}
    finally:
        stop()
    print(f"one scikit-image HOG of a 224 px sketch: {hog_ms:.2f} ms (medians over {len(pngs)} uploads x 2; "
          f"whole queries: medians of {n}, one client, one after another)")
    for name, parts, wh in (("POST /v1/sketch?type=" + a.type, B.sketch_parts(svc, a.type, uploads), sk_whole),
                            ("POST /v1/drape", B.drape_parts(svc, designs), dr_whole)):
        k = "sketch" if "sketch" in name else "drape"
        h = http[k]
        ray_ms, uv_ms = h["Ray Serve (HTTP, proxy + replica)"], h["uvicorn alone (HTTP, no Ray)"]
        B.print_budget(name, parts, {
            "whole query in process, wall": wh["service_wall_ms"], "whole query in process, CPU": wh["service_cpu_ms"],
            "the app in process (ASGI, no socket)": wh["asgi_ms"], "uvicorn alone (HTTP, no Ray) p50": uv_ms,
            "Ray Serve (HTTP) p50": ray_ms, "  of which the app (ASGI - service)": wh["asgi_ms"] - wh["service_wall_ms"],
            "  of which HTTP (uvicorn - ASGI)": uv_ms - wh["asgi_ms"], "  of which Serve's hop (Ray - uvicorn)": ray_ms - uv_ms,
            "Ray Serve p50 in HOG times": ray_ms / hog_ms})
    svc.close()
    return 0


def _design_args(raw: bytes) -> dict:
    d = json.loads(raw)
    return {"t": d["type"], "params": d.get("params"), "material": d.get("material"), "betas": d.get("betas")}


if __name__ == "__main__":
    from baseline import run_main

    sys.exit(run_main(main))
