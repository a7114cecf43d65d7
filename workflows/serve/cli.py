"""``garment serve`` / ``python -m workflows.serve``: check the models, start (or join) Ray,
deploy the app on host:port and run until interrupted.

Light at import (``garment``'s parser imports :func:`add_serve_args`): Ray, FastAPI and
torch load when the service starts."""

import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

from garment_ops.errors import GarmentError

from .config import ADMIN_TOKEN_ENV, APP_NAME, REPO, ServeConfig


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
    p.add_argument("--admin-token", help=f"the token POST /v1/admin/reload requires (default ${ADMIN_TOKEN_ENV}; on a "
                   "non-loopback --host without one, a random token is generated and printed)")


def serve_from_args(args: argparse.Namespace, *, ready=None, end_process: bool = False) -> int:
    """``garment serve``: start (or join) Ray, deploy the app on host:port, print the URL,
    run until Ctrl-C or SIGTERM, then let the requests in flight finish, delete the app and
    shut the local Ray down. ``end_process`` (the commands): once all that is done, end the
    process at once with the exit code, skipping the interpreter's teardown of MLflow's and
    Ray's modules (3-9 s of CPU on a busy 2-core machine: too long for a stop budget of 15 s)."""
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
    from .app import is_loopback

    token = getattr(args, "admin_token", None) or os.environ.get(ADMIN_TOKEN_ENV) or None
    generated = token is None and not is_loopback(args.host)
    if generated:  # exposed: the admin call must not be open to the network
        import secrets

        token = secrets.token_urlsafe(24)
    app_args = {"mlflow_uri": uri if not args.model_dir else None, "alias": args.alias, "model_dir": args.model_dir,
                "types": args.types, "reload_interval_s": args.reload_interval, "admin_token": token,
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

    from .deployment import build_app
    from .jobs import JOBS_ACTOR, JOBS_NAMESPACE
    from .proxy import NODE_ENV

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    address = args.address or os.environ.get("RAY_ADDRESS")
    if not address:  # the local Ray's proxy: a 503 for a request whose replica died, gRPC to the replica
        for k, v in NODE_ENV.items():
            os.environ.setdefault(k, v)
    init = {"address": address} if address else {"num_cpus": args.num_cpus, "include_dashboard": False}
    ray.init(**init, log_to_driver=False, configure_logging=False)
    stopped = False
    term = _StopOnTerm()  # after ray.init: Ray's own handler (a native stack dump and an abort) replaced
    try:
        serve.start(http_options={"host": args.host, "port": args.port})
        t0 = time.monotonic()
        serve.run(build_app(app_args), name=APP_NAME, route_prefix="/")
        url = f"http://{args.host}:{args.port}/"
        print(f"garment serve: the designers' service is up at {url} (API docs {url}docs, "
              f"models {json.dumps(_ready_models(url))}) in {time.monotonic() - t0:.0f} s; Ctrl-C stops it", flush=True)
        if generated:
            print(f"garment serve: {args.host} is not loopback, so POST /v1/admin/reload needs 'Authorization: Bearer "
                  f"{token}' (generated for this run; --admin-token or {ADMIN_TOKEN_ENV} sets your own)", flush=True)
        if ready is not None:
            ready(url)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        print("garment serve: " + ("SIGTERM received, " if term.received else "") + "stopping (requests in flight "
              "finish first)", file=sys.stderr, flush=True)
        stopped = True
        return 0
    finally:
        import logging

        term.stopping = True
        logging.getLogger("ray.serve").setLevel(logging.WARNING)  # the stop is the one line above
        try:
            serve.delete(APP_NAME)  # waits for the replicas to finish the requests in flight
        except Exception:  # noqa: BLE001 - Ray is going away anyway
            pass
        try:
            if not address:
                ray.kill(ray.get_actor(JOBS_ACTOR, namespace=JOBS_NAMESPACE))
        except Exception:  # noqa: BLE001
            pass
        ray.shutdown()
        term.restore()
        if stopped and end_process:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)


class _StopOnTerm:
    """SIGTERM (systemd, Kubernetes, ``kill``) takes Ctrl-C's path: a KeyboardInterrupt in the
    main thread, so that the app is deleted (Serve lets the requests in flight finish) and the
    local Ray shut down with every process it started. Installed after ``ray.init``, which
    puts its own handler in place (Ray's native one dumps a stack trace and aborts, leaving
    Ray's agents running). A SIGTERM once the shutdown has begun is ignored: it finishes."""

    def __init__(self):
        self.received = False
        self.stopping = False
        self._old = None
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGTERM, self._on_term)

    def _on_term(self, signum, frame):
        if self.received or self.stopping:
            return
        self.received = True
        raise KeyboardInterrupt

    def restore(self) -> None:
        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)
            self._old = None


def _ready_models(url: str) -> dict:
    import urllib.request

    try:
        with urllib.request.urlopen(url + "readyz", timeout=10) as r:
            return {t: v["version"] for t, v in json.loads(r.read())["models"].items()}
    except Exception:  # noqa: BLE001
        return {}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m workflows.serve",
                                description="The designers' service: a Ray Serve application with a FastAPI ingress.")
    add_serve_args(p)
    try:
        return serve_from_args(p.parse_args(argv), end_process=True)
    except GarmentError as exc:
        print(f"garment serve: error: {exc}", file=sys.stderr)
        return 2
