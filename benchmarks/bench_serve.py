"""Load test of the designers' service over loopback: N concurrent clients for T seconds per
endpoint; requests/s, p50 / p99 latency and errors.

    .venv/bin/python benchmarks/bench_serve.py --url http://127.0.0.1:8000/            # a running service
    .venv/bin/python benchmarks/bench_serve.py --mlflow-uri sqlite:////abs/mlflow.db   # starts garment serve

Sketch uploads are distinct drawings (the store's drapes drawn at 512 px, as a canvas would
send them), so nothing is answered from a cache. Targets on a 2-core machine: /v1/sketch
p50 < 50 ms and p99 < 150 ms at 8 clients, /v1/drape p50 < 20 ms, no errors.
"""

from __future__ import annotations

import argparse
import http.client
import io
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
    a = np.array(lat) * 1000 if lat else np.array([np.nan])
    return {"requests": len(lat) + len(errors), "rps": len(lat) / wall, "p50_ms": float(np.percentile(a, 50)),
            "p99_ms": float(np.percentile(a, 99)), "errors": len(errors), "error_kinds": sorted(set(errors))[:5]}


def start_service(uri: str, port: int, replicas: str = "1", alias: str = "production") -> tuple[subprocess.Popen, str]:
    tmp = tempfile.mkdtemp(prefix="gbench", dir="/tmp")
    env = {**os.environ, "TMPDIR": tmp, "RAY_TMPDIR": tmp, "RAY_USAGE_STATS_ENABLED": "0", "PYTHONPATH": str(REPO)}
    env.pop("RAY_ADDRESS", None)
    proc = subprocess.Popen([sys.executable, "-m", "garment_ops.cli", "serve", "--mlflow-uri", uri, "--port", str(port),
                             "--replicas", replicas, "--alias", alias],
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
    p.add_argument("--endpoints", default="drape,sketch,body,interpolate")
    p.add_argument("--json", action="store_true")
    p.add_argument("--alias", default="production", help="registry alias of the service it starts")
    p.add_argument("--soak", action="store_true", help="the soak instead of the table: mixed traffic, a replica "
                   "kill and a model swap (needs --mlflow-uri sqlite:////...: it serves a copy of that store)")
    a = p.parse_args(argv)
    if a.soak:
        from bench_soak import soak_from_args

        return soak_from_args(a, start_service, sketches, multipart)
    proc = None
    if not a.url:
        if not a.mlflow_uri:
            p.error("give --url of a running service or --mlflow-uri to start one")
        proc, a.url = start_service(a.mlflow_uri, a.port, a.replicas, a.alias)
    url = a.url if a.url.endswith("/") else a.url + "/"
    try:
        types = json.loads(urllib.request.urlopen(url + "v1/types", timeout=30).read())["types"][a.type]["params"]
        rng = random.Random(0)
        parts = [{"params": {s["name"]: rng.uniform(s["low"], s["high"]) for s in types},
                  "betas": [rng.uniform(-1, 1) for _ in range(10)]} for _ in range(64)]
        designs = [json.dumps({"type": a.type, **d}).encode() for d in parts]
        interp = [json.dumps({"type": a.type, "a": parts[i], "b": parts[i + 1], "steps": 8}).encode()
                  for i in range(0, 62, 2)]
        uploads = [multipart(png) for png in sketches(a.store, a.type, 32)]
        bodies = [json.dumps({"betas": [rng.uniform(-1, 1) for _ in range(10)]}).encode() for _ in range(8)]
        make = {
            "drape": lambda i: ("POST", "/v1/drape", designs[i % len(designs)], "application/json"),
            "sketch": lambda i: ("POST", f"/v1/sketch?type={a.type}", *uploads[i % len(uploads)]),
            "body": lambda i: ("POST", "/v1/body", bodies[i % len(bodies)], "application/json"),
            "interpolate": lambda i: ("POST", "/v1/interpolate", interp[i % len(interp)], "application/json"),
        }
        rows = []
        for ep in a.endpoints.split(","):
            for c in (int(x) for x in a.clients.split(",")):
                load(url, make[ep], c, min(3.0, a.seconds))  # warm-up
                r = load(url, make[ep], c, a.seconds)
                rows.append({"endpoint": f"/v1/{ep}", "clients": c, **r})
                if not a.json:
                    print(f"{rows[-1]['endpoint']:<16} {c:>3} clients  {r['requests']:>6} requests  {r['rps']:7.1f} req/s  "
                          f"p50 {r['p50_ms']:7.1f} ms  p99 {r['p99_ms']:7.1f} ms  errors {r['errors']}"
                          + (f" {r['error_kinds']}" if r["errors"] else ""), flush=True)
        if a.json:
            print(json.dumps({"url": url, "seconds": a.seconds, "rows": rows}, indent=1))
    finally:
        if proc is not None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
    return 0


if __name__ == "__main__":
    sys.exit(main())
