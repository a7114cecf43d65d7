"""The designers' service under faults: a replica killed under load is replaced by Ray Serve
and only the requests in flight fail, each with a 503 that says the replica died; SIGTERM
to ``garment serve`` lets the request in flight finish, exits 0 with one line and leaves no
process behind; the admin call's token. (The model swap under load is test_serve's.)"""

import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip("ray")
pytest.importorskip("fastapi")
pytest.importorskip("torch")

from conftest import free_port, kill_group, start_service  # noqa: E402
from test_serve import MEAN, call  # noqa: E402

from workflows.serve.proxy import REPLICA_LOST  # noqa: E402


def replica_pid(url: str) -> int:
    st, out, _ = call(url, "readyz", timeout=30)
    assert st == 200, out
    return int(out["replica_pid"])


def left_behind(pgid: int, tmp: str) -> list[str]:
    """Processes of the service's group, or started by its Ray (their environment names the
    service's temp dir: Ray's actors run in process groups of their own)."""
    mark = f"TMPDIR={tmp}".encode()
    out = []
    for p in os.listdir("/proc"):
        if not p.isdigit():
            continue
        try:
            with open(f"/proc/{p}/stat") as f:
                group = int(f.read().rsplit(")", 1)[1].split()[2])
            with open(f"/proc/{p}/environ", "rb") as f:
                env = f.read().split(b"\0")
            with open(f"/proc/{p}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace")[:120]
        except (OSError, ValueError, IndexError):
            continue
        if group == pgid or mark in env:
            out.append(f"{p} {cmd}")
    return out


def test_a_killed_replica_is_replaced_and_only_the_requests_in_flight_fail(service):
    """SIGKILL to the replica's worker process under three clients: Ray Serve starts a new
    replica by itself; the requests that failed were in flight at the kill, each a 503 naming
    the cause (not a hang, not a bare 500); the service is healthy again before the test ends."""
    url = service["url"]
    design = {"type": "skirt", "params": {"length": 0.4}, "betas": MEAN}
    old = replica_pid(url)
    rec, stop = [], threading.Event()

    def client():
        while not stop.is_set():
            t0 = time.monotonic()
            try:
                st, out, _ = call(url, "v1/drape", design, timeout=120)
            except OSError as exc:  # a reset connection, a timeout: recorded as a failure of its own kind
                st, out = type(exc).__name__, None
            rec.append((t0, time.monotonic(), st, out if st != 200 else None))

    threads = [threading.Thread(target=client) for _ in range(3)]
    for t in threads:
        t.start()
    try:
        time.sleep(1.5)
        t_kill = time.monotonic()
        os.kill(old, signal.SIGKILL)
        t0 = time.monotonic()
        while True:  # until a new replica answers (readiness waits for it in the proxy)
            try:
                new = replica_pid(url)
                if new != old:
                    break
            except (OSError, AssertionError):
                pass
            assert time.monotonic() - t0 < 180, "no new replica"
            time.sleep(0.5)
        time.sleep(1.0)
    finally:
        stop.set()
        for t in threads:
            t.join(150)
    in_flight = [r for r in rec if r[0] < t_kill < r[1]]
    failed = [r for r in rec if r[2] != 200]
    after = [r for r in rec if r[0] > t_kill and r[2] == 200]
    assert after, "no request succeeded after the kill"
    assert len(failed) <= len(in_flight), (len(failed), len(in_flight), failed[:3])
    for t_start, _, st, out in failed:
        assert t_start < t_kill, "a request sent after the kill failed"
        assert st == 503 and out == {"detail": REPLICA_LOST}, (st, out)
    assert call(url, "v1/drape", design)[0] == 200


def test_sigterm_drains_exits_0_with_one_line_and_leaves_nothing(serve_registry):
    """Its own ``garment serve`` (with an admin token): the admin call needs the token; then
    SIGTERM while a retargeting (seconds) is in flight: it is answered, the command exits 0
    with one line after its start-up output, no stack dump, and no process of its group or of
    its Ray is left."""
    token = "t0k3n-for-the-fault-test"
    proc, url, tmp = start_service(serve_registry["uri"], extra=("--admin-token", token))
    log = os.path.join(tmp, "serve.log")
    try:
        st, out, _ = call(url, "v1/admin/reload", {})
        assert st == 401 and "Authorization: Bearer" in out["detail"], out
        st, out, _ = call(url, "v1/admin/reload", {}, headers={"Authorization": "Bearer wrong-token-here"})
        assert st == 401, out
        st, out, _ = call(url, "v1/admin/reload", {}, headers={"Authorization": f"Bearer {token}"})
        assert st == 200 and set(out["models"]) == {"skirt", "kimono"}, out
        res = {}

        def slow():
            targets = [[0.8, 0.1 * i - 0.35] + [0.0] * 8 for i in range(8)]  # 8 bodies: the most one call takes
            body = {"type": "skirt", "params": {"length": 0.4}, "betas": MEAN, "targets": targets}
            res["status"], res["out"], _ = call(url, "v1/retarget", body, timeout=120)
            res["done"] = time.monotonic()

        th = threading.Thread(target=slow)
        th.start()
        # a retargeting to 8 new bodies takes ~0.5 s on a quiet machine (more on a busy one); the
        # request reaches the replica within milliseconds
        time.sleep(0.15)
        t_term = time.monotonic()
        proc.send_signal(signal.SIGTERM)  # to the command, as systemd and Kubernetes do
        code = proc.wait(120)
        stopped_in = time.monotonic() - t_term
        th.join(120)
        assert code == 0, open(log).read()[-3000:]
        assert res["done"] > t_term, "the request was answered before the SIGTERM: it tested no drain"
        assert res["status"] == 200 and len(res["out"]["results"]) == 8, res.get("out")
        text = open(log).read()
        assert "is up at" in text, text[-3000:]
        tail = text[text.index("is up at"):].strip().splitlines()[1:]  # what follows the start-up line
        assert tail == ["garment serve: SIGTERM received, stopping (requests in flight finish first)"], tail
        t0 = time.monotonic()
        while (left := left_behind(proc.pid, tmp)) and time.monotonic() - t0 < 15:
            time.sleep(0.5)
        assert not left, left
        print(f"SIGTERM to exit: {stopped_in:.1f} s")
    finally:
        kill_group(proc)
        shutil.rmtree(tmp, ignore_errors=True)


def test_admin_call_needs_the_token_or_a_loopback_client():
    """The rule itself (no Ray): with a token, the Bearer header must match; without one,
    only loopback clients; bind addresses count as loopback the same way."""
    from workflows.serve.app import admin_denied, is_loopback

    assert admin_denied("s3cret-token", "Bearer s3cret-token", "203.0.113.9") is None
    assert admin_denied("s3cret-token", "bearer s3cret-token", "127.0.0.1") is None
    for auth in (None, "", "Bearer", "Bearer s3cret", "Basic s3cret-token", "Bearer s3cret-token-and-more"):
        assert admin_denied("s3cret-token", auth, "127.0.0.1")[0] == 401, auth
    assert admin_denied(None, None, "127.0.0.1") is None and admin_denied(None, None, "::1") is None
    for client in ("203.0.113.9", "10.0.0.2", "testclient", None):
        status, why = admin_denied(None, "Bearer x", client)
        assert status == 403 and "--admin-token" in why and "\n" not in why
    assert all(is_loopback(h) for h in ("127.0.0.1", "127.0.0.2", "localhost", "::1", "[::1]"))
    assert not any(is_loopback(h) for h in ("0.0.0.0", "::", "192.0.2.2", "example.org", ""))
    assert "died" in REPLICA_LOST and "\n" not in REPLICA_LOST


def test_a_bad_admin_token_is_one_line(serve_registry, tmp_path):
    r = subprocess.run([sys.executable, "-m", "garment_ops.cli", "serve", "--mlflow-uri", serve_registry["uri"],
                        "--port", str(free_port()), "--admin-token", "short"],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 2 and "admin_token" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_every_node_of_the_rayservice_gets_the_proxy_settings():
    """What garment serve sets for its local Ray (the 503 middleware, gRPC to the replica) is
    set on every Ray container of the cluster manifest too: a node without it serves bare 500s."""
    from pathlib import Path

    import yaml

    from workflows.serve.proxy import NODE_ENV

    root = Path(__file__).resolve().parents[1]
    spec = yaml.safe_load((root / "cluster" / "kuberay" / "rayservice.yaml").read_text())["spec"]["rayClusterConfig"]
    groups = [spec["headGroupSpec"], *spec["workerGroupSpecs"]]
    containers = [c for g in groups for c in g["template"]["spec"]["containers"]]
    assert len(containers) >= 2
    for c in containers:
        env = {e["name"]: e.get("value") for e in c.get("env", [])}
        assert {k: env.get(k) for k in NODE_ENV} == NODE_ENV, c["name"]
