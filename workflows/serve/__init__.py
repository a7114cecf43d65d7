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

One module per concern:

- :mod:`.config` — :class:`ServeConfig` and the shared names and paths;
- :mod:`.models` — the model set: registry or folder loading, the alias watch, the swap;
- :mod:`.jobs` — the simulation hand-off: the queueing actor and its Ray task;
- :mod:`.service` — :class:`DesignService`, what each endpoint does, without HTTP;
- :mod:`.app` — :func:`make_app`: routes, request models, errors, the UI's files (no Ray);
- :mod:`.deployment` — the Serve ingress class and :func:`build_app`;
- :mod:`.cli` — ``garment serve`` / ``python -m workflows.serve``.

Importing this package loads none of them (``garment``'s parser imports it); each name
below is imported from its module on first use.
"""

from importlib import import_module

_EXPORTS = {
    "ServeConfig": "config",
    "Loaded": "models", "ModelSet": "models", "NotServed": "models",
    "SimulationJobs": "jobs", "Busy": "jobs",
    "DesignService": "service",
    "make_app": "app",
    "deployment_class": "deployment", "build_app": "deployment",
    "add_serve_args": "cli", "serve_from_args": "cli", "main": "cli",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
