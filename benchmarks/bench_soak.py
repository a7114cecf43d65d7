"""The soak of ``bench_serve.py --soak``: N clients (32) for T seconds (60) of mixed traffic
(sketch, drape, interpolate, retarget, pattern) against a ``garment serve`` it starts on a
copy of the given MLflow store; a third of the way in it SIGKILLs the replica's worker
process (its pid from /readyz), two thirds in it moves the alias of one type to a new
version (the same model registered again) and calls the admin reload: a model swap.

    .venv/bin/python benchmarks/bench_serve.py --soak --mlflow-uri sqlite:////work/exp/mlflow/mlflow.db \\
        --alias candidate --store /work/data/train-v1-body.zarr

Prints requests, errors by kind, p50 / p99 per endpoint, the kill's recovery time (from the
kill to the first success of a request sent after it), the requests in flight at the kill
against those that failed, and the failures around the swap. The store given is not
written: the copy is (artifacts are read where the store's versions point).
"""

from __future__ import annotations

import collections
import http.client
import json
import os
import random
import shutil
import signal
import subprocess
import tempfile
import threading
import time
import urllib.request

import numpy as np

ENDPOINTS = ("sketch", "drape", "interpolate", "retarget", "pattern")


def _registry_copy(uri: str, alias: str, swap_type: str) -> tuple[str, str, str, str]:
    """A copy of a sqlite store with ``swap_type``'s model at ``alias`` registered again as a
    new version. Returns (copy's URI, registered name, version at alias, new version)."""
    from mlflow.tracking import MlflowClient

    from workflows import tracking as T

    if not uri.startswith("sqlite:////"):
        raise SystemExit("--soak needs --mlflow-uri sqlite:////absolute/mlflow.db (it serves a copy of it)")
    tmp = tempfile.mkdtemp(prefix="gsoak", dir="/tmp")
    shutil.copy(uri[len("sqlite:///"):], os.path.join(tmp, "mlflow.db"))
    copy = f"sqlite:///{tmp}/mlflow.db"
    T.setup_uri(copy)  # the registry looks the version's logged model up in the current tracking store
    client = MlflowClient(copy, registry_uri=copy)
    name = T.registered_name(swap_type)
    mv = client.get_model_version_by_alias(name, alias)
    kw = {"model_id": mv.model_id} if getattr(mv, "model_id", None) else {}
    new = client.create_model_version(name, mv.source, mv.run_id, description="bench_serve --soak: the swap", **kw)
    return copy, name, str(mv.version), str(new.version)


def _requests(url: str, garment_type: str, store: str, sketches, multipart) -> dict:
    """Per endpoint, a function of i -> (method, path, body, content type)."""
    types = json.loads(urllib.request.urlopen(url + "v1/types", timeout=30).read())["types"][garment_type]["params"]
    rng = random.Random(1)
    parts = [{"params": {s["name"]: rng.uniform(s["low"], s["high"]) for s in types},
              "betas": [rng.uniform(-1, 1) for _ in range(10)]} for _ in range(64)]
    designs = [json.dumps({"type": garment_type, **d}).encode() for d in parts]
    interp = [json.dumps({"type": garment_type, "a": parts[i], "b": parts[i + 1], "steps": 8}).encode()
              for i in range(0, 62, 2)]
    retarget = [json.dumps({"type": garment_type, **parts[i], "targets": [parts[i + 1]["betas"]]}).encode()
                for i in range(0, 62, 2)]
    uploads = [multipart(png) for png in sketches(store, garment_type, 32)]
    js = "application/json"
    return {
        "sketch": lambda i: ("POST", f"/v1/sketch?type={garment_type}", *uploads[i % len(uploads)]),
        "drape": lambda i: ("POST", "/v1/drape", designs[i % len(designs)], js),
        "interpolate": lambda i: ("POST", "/v1/interpolate", interp[i % len(interp)], js),
        "retarget": lambda i: ("POST", "/v1/retarget", retarget[i % len(retarget)], js),
        "pattern": lambda i: ("POST", "/v1/pattern?format=svg", designs[i % len(designs)], js),
    }


def _kind(status, body: bytes) -> str:
    try:
        detail = json.loads(body).get("detail", "")
    except (ValueError, AttributeError):
        detail = body[:80].decode(errors="replace")
    return f"{status} {str(detail)[:90]}".strip()


def run_soak(url: str, make: dict, clients: int, seconds: float, kill_at: float | None, swap) -> dict:
    """``clients`` threads, each cycling through the endpoints on its own keep-alive
    connection, for ``seconds``. ``kill_at`` s: SIGKILL the replica; ``swap``: (at s, a
    function that moves the alias and reloads). Returns the records and the events' times."""
    port = int(url.rstrip("/").rsplit(":", 1)[1])
    rec, lock = [], threading.Lock()
    t_start = time.monotonic()
    t_end = t_start + seconds
    events: dict = {}

    def worker(k: int):
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
        i = k
        while time.monotonic() < t_end:
            ep = ENDPOINTS[i % len(ENDPOINTS)]
            method, path, body, ctype = make[ep](i // len(ENDPOINTS))
            i += clients
            t0 = time.monotonic()
            try:
                conn.request(method, path, body=body, headers={"Content-Type": ctype})
                r = conn.getresponse()
                data = r.read()
                status = r.status
            except (OSError, http.client.HTTPException) as exc:
                status, data = type(exc).__name__, b""
                conn.close()
                conn = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
            with lock:
                rec.append((t0, time.monotonic(), ep, status, b"" if status == 200 else data[:300]))
        conn.close()

    def director():
        if kill_at is not None:
            time.sleep(max(0.0, t_start + kill_at - time.monotonic()))
            pid = json.loads(urllib.request.urlopen(url + "readyz", timeout=60).read())["replica_pid"]
            events["kill"] = time.monotonic()
            os.kill(pid, signal.SIGKILL)
            events["killed_pid"] = pid
        if swap is not None:
            at, do = swap
            time.sleep(max(0.0, t_start + at - time.monotonic()))
            events["swap"] = time.monotonic()
            events["swap_result"] = do()
            events["swap_done"] = time.monotonic()

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(clients)]
    d = threading.Thread(target=director)
    for t in threads:
        t.start()
    d.start()
    for t in threads:
        t.join()
    d.join()
    events["wall"] = time.monotonic() - t_start
    return {"records": rec, "events": events}


def summarise(res: dict) -> dict:
    rec, ev = res["records"], res["events"]
    ok = collections.defaultdict(list)
    errors: collections.Counter = collections.Counter()
    for t0, t1, ep, st, body in rec:
        if st == 200:
            ok[ep].append(1000 * (t1 - t0))
        else:
            errors[f"{ep}: {_kind(st, body)}"] += 1
    per = {ep: {"ok": len(ok[ep]), "failed": sum(1 for r in rec if r[2] == ep and r[3] != 200),
                "p50_ms": float(np.percentile(ok[ep], 50)) if ok[ep] else None,
                "p99_ms": float(np.percentile(ok[ep], 99)) if ok[ep] else None} for ep in ENDPOINTS}
    out = {"requests": len(rec), "errors": sum(errors.values()), "errors_by_kind": dict(errors.most_common()),
           "wall_s": ev["wall"], "rps": len(rec) / ev["wall"], "endpoints": per}
    if "kill" in ev:
        tk = ev["kill"]
        in_flight = [r for r in rec if r[0] < tk < r[1]]
        failed_kill = [r for r in rec if r[3] != 200 and r[0] < tk < r[1]]
        after = [r[1] for r in rec if r[0] > tk and r[3] == 200]
        out["errors_outside_the_kill"] = sum(1 for r in rec if r[3] != 200) - len(failed_kill)
        out["kill"] = {"pid": ev["killed_pid"], "in_flight": len(in_flight), "failed_in_flight": len(failed_kill),
                       "failed_sent_after": sum(1 for r in rec if r[3] != 200 and r[0] >= tk),
                       "recovery_s": (min(after) - tk) if after else None,
                       "failure_statuses": sorted({str(r[3]) for r in failed_kill})}
    if "swap" in ev:
        ts = ev["swap"]
        window = [r for r in rec if r[1] >= ts and r[0] <= ev["swap_done"] + 10.0]
        out["swap"] = {"result": ev["swap_result"], "requests_around": len(window),
                       "failed_around": sum(1 for r in window if r[3] != 200),
                       "reload_s": ev["swap_done"] - ts}
    return out


def soak_from_args(a, start_service, sketches, multipart) -> int:
    if not a.mlflow_uri:
        raise SystemExit("--soak starts its own service: give --mlflow-uri sqlite:////abs/mlflow.db (and --alias)")
    clients = int(a.clients) if a.clients.isdigit() else 32
    seconds = a.seconds if a.seconds != 15.0 else 60.0
    copy, name, old, new = _registry_copy(a.mlflow_uri, a.alias, a.type)
    proc, url = start_service(copy, a.port, a.replicas, a.alias)
    try:
        make = _requests(url, a.type, a.store, sketches, multipart)

        def swap():
            from mlflow.tracking import MlflowClient

            MlflowClient(copy, registry_uri=copy).set_registered_model_alias(name, a.alias, new)
            req = urllib.request.Request(url + "v1/admin/reload", data=b"{}", headers={"Content-Type": "application/json"})
            got = json.loads(urllib.request.urlopen(req, timeout=120).read())["models"]
            return {"type": a.type, "from": old, "to": new, "now": got.get(a.type)}

        for ep in ENDPOINTS:  # warm each path once
            m, path, body, ctype = make[ep](0)
            urllib.request.urlopen(urllib.request.Request(url + path.lstrip("/"), data=body, method=m,
                                                          headers={"Content-Type": ctype}), timeout=120).read()
        cpu0 = os.times()
        res = run_soak(url, make, clients, seconds, seconds / 3, (2 * seconds / 3, swap))
        cpu1 = os.times()
        out = summarise(res)
        out.update(clients=clients, seconds=seconds, load_generator_cpu_s=(cpu1.user - cpu0.user) + (cpu1.system - cpu0.system))
        t0 = time.monotonic()
        os.kill(proc.pid, signal.SIGTERM)
        out["sigterm"] = {"exit_code": proc.wait(60), "seconds": time.monotonic() - t0}
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        shutil.rmtree(os.path.dirname(copy[len("sqlite:///"):]), ignore_errors=True)
    if a.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"soak: {clients} clients, {out['wall_s']:.0f} s, {out['requests']} requests ({out['rps']:.1f}/s), "
          f"{out['errors']} errors; load generator {out['load_generator_cpu_s']:.1f} s CPU")
    for ep, r in out["endpoints"].items():
        p50 = f"{r['p50_ms']:8.0f}" if r["p50_ms"] is not None else "       -"
        p99 = f"{r['p99_ms']:8.0f}" if r["p99_ms"] is not None else "       -"
        print(f"  /v1/{ep:<12} {r['ok']:>6} ok {r['failed']:>4} failed   p50 {p50} ms   p99 {p99} ms")
    if "errors_outside_the_kill" in out:
        print(f"  errors other than requests in flight at the kill: {out['errors_outside_the_kill']}")
    for kind, n in out["errors_by_kind"].items():
        print(f"  error x{n}: {kind}")
    k = out.get("kill")
    if k:
        rec = f"{k['recovery_s']:.1f} s" if k["recovery_s"] is not None else "never"
        print(f"kill: replica pid {k['pid']} SIGKILLed with {k['in_flight']} requests in flight: {k['failed_in_flight']} "
              f"of them failed ({', '.join(k['failure_statuses']) or 'none'}), {k['failed_sent_after']} sent after it "
              f"failed; recovery (first success sent after the kill) {rec}")
    sw = out.get("swap")
    if sw:
        r = sw["result"]
        print(f"swap: {r['type']} {r['from']} -> {r['to']} (served now: {r['now']}, reload {sw['reload_s']:.1f} s): "
              f"{sw['failed_around']} of {sw['requests_around']} requests around it failed")
    st = out["sigterm"]
    print(f"SIGTERM after the soak: exit {st['exit_code']} in {st['seconds']:.1f} s")
    return 0
