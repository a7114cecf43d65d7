"""The Ray Serve deployment: a thin ingress class over the HTTP app, and the application
builder that ``serve deploy cluster/serve.yaml`` and the RayService name
(``import_path: workflows.serve:build_app``)."""

from .app import make_app
from .config import ServeConfig
from .service import DesignService

SKETCH_BATCH = 8
"""At most this many concurrent sketch queries share one pass of the networks."""
SKETCH_BATCH_WAIT_S = 0.0
"""How long a pass waits for more queries: none. A lone query is not delayed; under load
the queries that arrived while the previous pass ran form the next one."""


def deployment_class():
    """The Serve ingress class (built on call: nothing of Ray at import)."""
    import asyncio

    from ray import serve

    @serve.ingress()
    class GarmentService:
        def __init__(self, config: dict):
            self.service = DesignService(ServeConfig.from_dict(config))

        def __serve_build_asgi_app__(self):
            return make_app(self.service, sketch_infer=self.sketch_infer)

        @serve.batch(max_batch_size=SKETCH_BATCH, batch_wait_timeout_s=SKETCH_BATCH_WAIT_S)
        async def _sketch_pass(self, jobs: list) -> list:
            # each item is that caller's Prediction or its own exception (a bad sketch fails alone)
            return await asyncio.get_running_loop().run_in_executor(None, self.service.infer_sketches, jobs)

        async def sketch_infer(self, job):
            """One prepared sketch through the shared (batched) pass of the networks."""
            out = await self._sketch_pass(job)
            if isinstance(out, Exception):
                raise out
            return out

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
            # a dead replica is noticed within 2 s and replaced (recovery <= 30 s with model loading);
            # a stop lets the requests in flight finish for up to 8 s (garment serve's SIGTERM budget: 15 s)
            "health_check_period_s": 2, "graceful_shutdown_wait_loop_s": 0.5, "graceful_shutdown_timeout_s": 8}
    if replicas == "auto":
        opts["autoscaling_config"] = {"min_replicas": 1, "max_replicas": 4, "target_ongoing_requests": 4}
    else:
        opts["num_replicas"] = int(replicas)
    return serve.deployment(deployment_class()).options(**opts).bind(a)
