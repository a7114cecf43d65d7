"""The simulation hand-off: one small named actor queues Newton drapes as Ray tasks and
keeps their results, so that serving keeps its cores and any replica can poll any job."""

import time
import uuid
from typing import Any

import numpy as np

from garment_ops.errors import GarmentError

JOBS_ACTOR = "garment-simulations"
JOBS_NAMESPACE = "garment"


def _simulate_task(design: dict, resolution: str, budget_s: float) -> dict:
    """A Ray task: drape one design with Newton (one CPU)."""
    from garment_ops.learn.design import check_design

    from ..simulate import simulate_design

    d = check_design(design["type"], design["params"], design["material"], design["betas"])
    out = simulate_design(d, resolution, budget_s)
    if out.get("verts") is not None:
        out["verts"] = np.asarray(out["verts"], np.float64)
    return out


class SimulationJobs:
    """A small actor (zero CPUs) that queues simulation tasks and keeps their results.

    Every replica reaches the same one by name, so an id given by one replica can be
    polled at any other. A task whose worker died is a ``failed`` job with the reason."""

    def __init__(self, max_running: int = 1, max_queued: int = 16, keep: int = 64):
        self.max_running, self.max_queued, self.keep = int(max_running), int(max_queued), int(keep)
        self.jobs: dict[str, dict] = {}
        self.queue: list[str] = []
        self.refs: dict[str, Any] = {}

    def submit(self, design: dict, resolution: str, budget_s: float) -> dict:
        self._poll()
        if len(self.queue) >= self.max_queued:
            return {"error": f"{len(self.queue)} simulations are waiting already; try again later"}
        jid = uuid.uuid4().hex[:16]
        self.jobs[jid] = {"id": jid, "status": "queued", "submitted": time.time(), "design": design,
                          "resolution": resolution, "budget_s": budget_s}
        self.queue.append(jid)
        self._start()
        return {"id": jid, "status": self.jobs[jid]["status"]}

    def _start(self) -> None:
        import ray

        task = ray.remote(num_cpus=1, max_retries=0)(_simulate_task)
        while self.queue and len(self.refs) < self.max_running:
            jid = self.queue.pop(0)
            j = self.jobs[jid]
            self.refs[jid] = task.remote(j["design"], j["resolution"], j["budget_s"])
            j.update(status="running", started=time.time())

    def _poll(self) -> None:
        import ray

        if self.refs:
            ready, _ = ray.wait(list(self.refs.values()), num_returns=len(self.refs), timeout=0)
            done = {r.hex() for r in ready}
            for jid, ref in list(self.refs.items()):
                if ref.hex() not in done:
                    continue
                j = self.jobs[jid]
                del self.refs[jid]
                j["finished"] = time.time()
                try:
                    res = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - a killed worker, an OOM: a recorded failure
                    j.update(status="failed", reason="worker_died" if "died" in str(exc).lower() else "task_error",
                             error=str(exc).splitlines()[0][:300] if str(exc) else type(exc).__name__)
                    continue
                if res.get("verts") is None:
                    j.update(status="failed", reason=res.get("reason") or "no_drape",
                             error=res.get("message") or f"the drape failed ({res.get('reason')})",
                             quality=res.get("quality"))
                else:
                    j.update(status="done", result=res)
        self._start()
        finished = [k for k, j in self.jobs.items() if j["status"] in ("done", "failed")]
        for k in sorted(finished, key=lambda k: self.jobs[k].get("finished", 0))[:-self.keep or None]:
            if len(finished) > self.keep:
                self.jobs.pop(k, None)
                finished.remove(k)

    def status(self, jid: str) -> dict | None:
        self._poll()
        j = self.jobs.get(jid)
        if j is None:
            return None
        now = time.time()
        out = {"id": jid, "status": j["status"], "design": j["design"], "resolution": j["resolution"],
               "elapsed_s": round((j.get("finished") or now) - j["submitted"], 2)}
        if j["status"] == "queued":
            out["position"] = self.queue.index(jid) + 1 if jid in self.queue else 0
        if "started" in j:
            out["running_s"] = round((j.get("finished") or now) - j["started"], 2)
        if j["status"] == "failed":
            out.update(reason=j.get("reason"), error=j.get("error"))
        if j["status"] == "done":
            r = j["result"]
            out.update(verts=r["verts"], faces=r["faces"], uv=r["uv"], quality=r.get("quality"),
                       drape_status=r["status"], seconds=r.get("seconds"))
        return out


def jobs_actor(max_running: int, max_queued: int):
    """The one :class:`SimulationJobs` actor (zero CPUs, detached, named ``JOBS_ACTOR``):
    made by the first replica that asks, found by every other."""
    import ray

    return ray.remote(num_cpus=0)(SimulationJobs).options(
        name=JOBS_ACTOR, namespace=JOBS_NAMESPACE, get_if_exists=True, lifetime="detached",
        max_concurrency=1).remote(max_running, max_queued)


class Busy(GarmentError):
    """The simulation queue is full (the HTTP app answers 429)."""
