"""Re-render a store's sketches from its drapes on Ray: ``garment dataset resketch STORE``.

No simulation: one Ray task per ok sample draws the sample's sketches with today's sketch
code (:mod:`garment_ops.dataset.resketch`, the same augment seeds and template faces a
build uses) and writes its own chunks. In place, or with ``--out URL`` on a copy (the
source is only read). The driver holds the store's lease like a build, records a
"being resketched" identity per type before the first task and today's identity once
every ok sample of the type is redrawn, and appends a record of the run to the root
attributes (``resketches``). Ctrl-C (or SIGTERM) stops cleanly: what is drawn is kept,
and the same command finishes the rest without redrawing it.

Runs embedded (a local Ray of ``--workers`` CPUs) or on a cluster (``--address`` or
RAY_ADDRESS); ``--workers`` caps the tasks in flight either way.
"""

from __future__ import annotations

import argparse
import collections
import json
import logging
import os
import signal
import sys
import time
from dataclasses import dataclass, field

from garment_ops.dataset import store as S
from garment_ops.errors import GarmentError

log = logging.getLogger("garment.resketch")

# ---------------------------------------------------------------- the Ray task

_WORKER: dict = {}


def resketch_task(url: str, garment_type: str, index: int, pass_no: int, config_dict: dict, build_seed: int,
                  storage_options: dict | None = None) -> dict:
    """Body of the Ray task: redraw one sample (this process keeps the group, faces and config)."""
    import numpy as np

    from garment_ops.dataset.resketch import resketch_sample
    from garment_ops.sketch import SketchConfig

    t0, c0 = time.perf_counter(), time.process_time()
    key = (url, garment_type, json.dumps(config_dict, sort_keys=True))
    if _WORKER.get("key") != key:
        grp = S.open_root(url, "r+", storage_options)[garment_type]
        _WORKER.update(key=key, grp=grp, faces=np.asarray(grp.attrs["template_faces"], np.int64),
                       config=SketchConfig.from_dict(config_dict))
    out = resketch_sample(_WORKER["grp"], garment_type, index, pass_no, _WORKER["config"], _WORKER["faces"],
                          build_seed)
    out["seconds"]["task"] = time.perf_counter() - t0
    out["seconds"]["cpu"] = time.process_time() - c0
    return out


# ---------------------------------------------------------------- the report


@dataclass
class ResketchReport:
    """What one resketch invocation did."""

    store: str
    status: str = "finished"
    """"finished", "incomplete" (samples could not be drawn) or "interrupted"."""
    source: str | None = None
    """The store copied to ``store`` (``--out``), else None."""
    copy: str | None = None
    """"copied" or "resumed" (an earlier copy of the same store) with --out."""
    types: dict = field(default_factory=dict)
    """Per type: ok, resketched (this run), done_before (this pass, earlier runs), current
    (already drawn by today's code), sketch_error, remaining, framing (after this run)."""
    errors: list = field(default_factory=list)
    """[(type, index, reason)] of samples that could not be drawn (their old sketches kept)."""
    identity: dict | None = None
    code_version: str = ""
    workers: float = 0.0
    wall_s: float = 0.0
    cpu_s: float = 0.0
    """CPU seconds of the tasks and the driver together."""
    seconds: dict = field(default_factory=dict)

    @property
    def resketched(self) -> int:
        return sum(p.get("resketched", 0) for p in self.types.values())

    def to_dict(self) -> dict:
        d = dict(self.__dict__)
        d["errors"] = [{"type": t, "index": i, "reason": r} for t, i, r in self.errors[:100]]
        d["sketch_errors"] = len(self.errors)
        d["resketched"] = self.resketched
        d["samples_per_min"] = 60.0 * self.resketched / self.wall_s if self.wall_s > 0 else 0.0
        return d


# ---------------------------------------------------------------- the driver


def run_resketch(store: str, *, out: str | None = None, workers: int | None = None, address: str | None = None,
                 tty: bool | None = None, storage_options: dict | None = None) -> ResketchReport:
    """Resketch ``store`` in place, or a copy of it at ``out``. Refuses (GarmentError, nothing
    written) a missing, foreign or read-only store and one whose lease another driver holds."""
    from garment_ops.dataset import lease as L
    from garment_ops.dataset.resketch import check_writable, copy_store

    t0, c0 = time.monotonic(), time.process_time()
    if workers is not None and workers < 1:
        raise GarmentError(f"--workers must be at least 1, got {workers}")
    src = S.normalise_url(store)
    S.check_root(S.open_root(src, "r", storage_options), src)  # missing or foreign: refused before any write
    dst = S.normalise_url(out) if out else src
    if out:
        if dst.rstrip("/") == src.rstrip("/"):
            raise GarmentError("--out names the store itself: leave --out out to resketch in place")
        if not S.is_remote(dst) and not S.is_remote(src) and dst.startswith(src.rstrip("/") + "/"):
            raise GarmentError(f"--out {out} lies inside the store {store}: give a path outside it")
        holder = L.holder_of(src, storage_options)
        if holder:
            raise GarmentError(f"the store {src} is in use by {L.describe(holder)}: copy it when that has finished")
    check_writable(dst)
    lease = L.acquire(dst, f"garment dataset resketch{' --out' if out else ''}", storage_options)
    try:
        report = ResketchReport(store=dst, source=src if out else None)
        if out:
            tc = time.monotonic()
            report.copy = copy_store(src, dst, storage_options)
            report.seconds["copy"] = time.monotonic() - tc
            lease.renew(force=True)
        _run(report, lease, workers=workers, address=address, tty=tty, storage_options=storage_options)
    finally:
        lease.release()
    report.wall_s = time.monotonic() - t0
    report.cpu_s += time.process_time() - c0
    report.seconds.update(wall=report.wall_s, cpu=report.cpu_s)
    return report


def _plan(url: str, storage_options: dict | None) -> tuple[dict, int]:
    """Per type: what to draw with which pass; records "being resketched" identities.
    Returns ({type: plan}, build seed)."""
    import numpy as np

    from garment_ops.dataset.resketch import current_identity, ensure_markers, read_markers, set_identity, \
        target_identity
    from garment_ops.sketch.identity import is_resketching, resketching_identity, same_identity, sketch_config_of

    root = S.open_root(url, "r+", storage_options)
    attrs = S.check_root(root, url)
    build_seed = int(attrs["config"]["seed"])
    plans = {}
    for t in attrs["identity"]["garment_types"]:
        if t not in root:
            raise GarmentError(f"the store at {url} lists {t} but has no such group: it is damaged "
                               f"(garment dataset verify {url} --repair recreates it)")
        grp = root[t]
        status, _, _, bad = S.read_status_robust(grp)
        if bad.any():
            raise GarmentError(f"the store at {url} is damaged: {int(bad.sum())} {t} sample(s) cannot be read "
                               f"(garment dataset verify {url} checks it)")
        ok = status == S.OK
        target = target_identity(grp)
        cur = current_identity(grp)
        p = {"ok": int(ok.sum()), "resketched": 0, "done_before": 0, "current": 0, "sketch_error": 0,
             "remaining": 0, "pass": None, "todo": [], "target": target}
        if not is_resketching(cur) and same_identity(cur, target):
            p.update(current=p["ok"], framing=cur["framing"]["rule"])
            plans[t] = p
            continue
        with S.writing(url):
            ensure_markers(grp)
        passes, _ = read_markers(grp)
        if is_resketching(cur) and same_identity(cur.get("to", {}), target):
            k = int(cur["pass"])  # an unfinished pass of today's code: resume it
        else:
            old = cur.get("from", {}) if is_resketching(cur) else cur
            k = int(max(int(passes.max(initial=0)), int(cur.get("pass", 0) or 0))) + 1
            with S.writing(url):
                set_identity(S.open_root(url, "r+", storage_options)[t], resketching_identity(old, target, k))
        done = ok & (passes == k)
        p.update(**{"pass": k, "done_before": int(done.sum()), "framing": "in progress",
                    "todo": [int(i) for i in np.flatnonzero(ok & ~done)],
                    "config": sketch_config_of(target).to_dict()})
        plans[t] = p
    return plans, build_seed


def _finish_types(url: str, plans: dict, storage_options: dict | None) -> None:
    """Record today's identity on every type whose ok samples all carry its pass."""
    from garment_ops.dataset.resketch import read_markers, set_identity

    root = S.open_root(url, "r+", storage_options)
    for t, p in plans.items():
        if p["pass"] is None:
            continue
        grp = root[t]
        status, _, _, _ = S.read_status_robust(grp)
        passes, _ = read_markers(grp)
        left = int(((status == S.OK) & (passes != p["pass"])).sum())
        p["remaining"] = left
        if left == 0:
            with S.writing(url):
                set_identity(S.open_root(url, "r+", storage_options)[t], p["target"])
            p["framing"] = p["target"]["framing"]["rule"]


def _run(report: ResketchReport, lease, *, workers: int | None, address: str | None, tty: bool | None,
         storage_options: dict | None) -> None:
    import ray

    from .build_dataset import Progress, _in_main_thread, _init_ray, code_version

    url = report.store
    report.code_version = code_version()
    started = time.time()
    plans, build_seed = _plan(url, storage_options)
    todo = sorted((i, t) for t, p in plans.items() for i in p["todo"])  # interleave the types
    already = sum(p["done_before"] + p["current"] for p in plans.values())
    log.info("store %s: %d samples to resketch, %d done before", url, len(todo), already)
    seconds: collections.Counter = collections.Counter()
    own_ray = False
    progress = None
    old_term = signal.getsignal(signal.SIGTERM)
    in_main = _in_main_thread()
    inflight: dict = {}
    try:
        if todo:
            own_ray = _init_ray(address, workers)
            cpus = float(ray.cluster_resources().get("CPU", 1.0))
            limit = max(1, min(int(workers), int(cpus)) if workers else int(cpus))
            report.workers = min(limit, len(todo))
            task = ray.remote(resketch_task).options(num_cpus=1, max_retries=3, retry_exceptions=[OSError],
                                                     name="resketch_sample")
            progress = Progress(len(todo), already, 10.0, tty, name="resketch", labels=("drawn", "errors"))
            queue = collections.deque(todo)

            def on_term(signum, frame):  # ray job stop sends SIGTERM: stop like Ctrl-C
                raise KeyboardInterrupt

            if in_main:
                signal.signal(signal.SIGTERM, on_term)
            while queue or inflight:
                while queue and len(inflight) < limit:
                    i, t = queue.popleft()
                    p = plans[t]
                    ref = task.remote(url, t, i, p["pass"], p["config"], build_seed, storage_options)
                    inflight[ref] = (t, i)
                ready, _ = ray.wait(list(inflight), num_returns=1, timeout=1.0)
                for ref in ready:
                    t, i = inflight.pop(ref)
                    try:
                        res = ray.get(ref)
                    except ray.exceptions.RayError as exc:  # a worker lost past its retries, a task error
                        msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
                        res = {"status": "sketch_error", "reason": f"task failed: {msg}", "seconds": {}}
                    for k, v in res.get("seconds", {}).items():
                        seconds[k] += float(v)
                    if res["status"] == "sketch_error":
                        plans[t]["sketch_error"] += 1
                        report.errors.append((t, i, res.get("reason", "?")))
                        log.error("%s %d could not be drawn: %s", t, i, res.get("reason"))
                        progress.update("failed", "sketch_error")
                    else:
                        if res["status"] == "resketched":
                            plans[t]["resketched"] += 1
                        progress.update("ok", None)
                progress.tick()
                lease.renew()
            progress.tick(force=True)
    except KeyboardInterrupt:
        report.status = "interrupted"
        log.warning("interrupted: letting %d samples in flight finish; drawn samples are kept", len(inflight))
        # a sample takes ~0.1 s: wait for those in flight rather than force-cancel them (a task
        # that completed as it was cancelled crashed Ray's core worker: "not pending <task id>")
        _, late = ray.wait(list(inflight), num_returns=len(inflight), timeout=10.0) if inflight else ([], [])
        for ref in late:
            ray.cancel(ref, force=True)
    except GarmentError:  # the lease was lost: another driver owns the store now
        for ref in inflight:
            ray.cancel(ref, force=True)
        raise
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, old_term)
        if progress is not None:
            progress.close()
        if own_ray:
            ray.shutdown()
        report.cpu_s = float(seconds.get("cpu", 0.0))
        report.seconds = {k: float(v) for k, v in seconds.items() if k != "cpu"}
        try:
            lease.renew(force=True)
            owned = True
        except GarmentError:
            owned = False
        if owned:
            _finish_types(url, plans, storage_options)
            if report.status == "finished" and report.errors:
                report.status = "incomplete"
            for t, p in plans.items():
                report.types[t] = {k: p[k] for k in ("ok", "resketched", "done_before", "current", "sketch_error",
                                                     "remaining", "framing")}
            idents = [p["target"] for p in plans.values()]
            report.identity = idents[0] if idents and all(i == idents[0] for i in idents) else \
                {t: p["target"] for t, p in plans.items()}
            S.update_root_attrs(url, {"resketches": list(_records(url, storage_options)) + [{
                "status": report.status, "started_at": started, "finished_at": time.time(),
                "wall_s": time.time() - started, "cpu_s": report.cpu_s, "code_version": report.code_version,
                "source": report.source, "types": report.types,
                "errors": [{"type": t, "index": i, "reason": r} for t, i, r in report.errors[:100]],
                "sketch_errors": len(report.errors), "identity": report.identity,
            }]}, storage_options)
        if report.status == "interrupted":
            print("resketch: interrupted; drawn samples are kept: run the same command again to continue",
                  file=sys.stderr, flush=True)


def _records(url: str, storage_options: dict | None) -> list:
    return list(dict(S.open_root(url, "r", storage_options).attrs).get("resketches", []))[-99:]


# ---------------------------------------------------------------- command line


def add_resketch_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("store", metavar="STORE", help="a dataset store path or fsspec URL")
    p.add_argument("--out", metavar="URL", help="copy the store to URL first and resketch the copy (the source is "
                   "only read); running it again with the same --out continues on the copy")
    p.add_argument("--workers", type=int, metavar="N", help="at most N samples at once (and the CPUs of the "
                   "embedded Ray; default: all)")
    p.add_argument("--address", metavar="ADDR", help="Ray cluster address (default: RAY_ADDRESS, else a local Ray)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def format_report(r: ResketchReport) -> str:
    from garment_ops.sketch.identity import describe_framing

    where = f"{r.store} (a copy of {r.source})" if r.source else r.store
    lines = [f"resketch {r.status}: {where}; {r.resketched} sample(s) drawn this run in {r.wall_s:.0f} s wall, "
             f"{r.cpu_s:.0f} s CPU on {r.workers:g} worker(s)"]
    lines.append(f"{'type':8} {'ok':>6} {'drawn':>6} {'before':>7} {'current':>8} {'errors':>7} {'left':>5}  framing")
    for t, p in r.types.items():
        lines.append(f"{t:8} {p['ok']:>6} {p['resketched']:>6} {p['done_before']:>7} {p['current']:>8} "
                     f"{p['sketch_error']:>7} {p['remaining']:>5}  {p['framing']}")
    if r.identity and "framing" in r.identity:
        lines.append(f"sketches: {describe_framing(r.identity['framing'])}, sketch code version "
                     f"{r.identity.get('version')}, code {r.code_version}")
    return "\n".join(lines)


def resketch_from_args(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    report = run_resketch(args.store, out=args.out, workers=args.workers, address=args.address)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2, default=str))
    else:
        print(format_report(report))
    if report.status == "interrupted":
        return 130
    if report.errors:
        t, i, reason = report.errors[0]
        print(f"resketch: error: {len(report.errors)} sample(s) could not be drawn (first: {t} {i}: {reason}); "
              "their drapes, status and old sketches are kept and their types stay marked as being resketched: "
              f"run garment dataset resketch {report.store} again once the cause is fixed", file=sys.stderr)
        return 1
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m workflows.resketch", description=__doc__.split("\n\n")[0])
    add_resketch_args(p)
    args = p.parse_args(argv)
    try:
        return resketch_from_args(args)
    except GarmentError as exc:
        from garment_ops.limits import one_line

        print(f"resketch: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"resketch: error: {exc.strerror or exc}" + (f": {exc.filename}" if exc.filename else ""),
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("resketch: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
