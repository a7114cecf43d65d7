"""Build a garment dataset on Ray: ``python -m workflows.build_dataset --config FILE``.

The same entrypoint runs embedded (no address: a local Ray is started with
``workers`` CPUs) and under ``ray job submit`` (RAY_ADDRESS is set, or
``--address``). Data flows one way: the driver creates or grows the Zarr store,
then one Ray task per pending sample (one CPU each) makes the sample from
(seed, type, index), drapes it with its worker process's warm Draper, renders
its sketches and writes its own chunks, the status last.

Why tasks and not actors: Ray reuses a worker process for the tasks of one job,
so a per-process Draper stays warm across samples (kernels compile once per
process, from Warp's disk cache after the first), and Ray retries a task whose
worker process or node died (``max_retries``) and schedules it on any node with
a free CPU, with no actor pool to restart or rebalance. A retried task skips a
sample whose status was already written.

Faults: a sample that still fails after its retries is recorded as failed with
its reason (``worker_lost``, ``hard_timeout``, ``task_error``); Ctrl-C or
``ray job stop`` (SIGTERM) cancels what is in flight and leaves a consistent
store: what was finished is ok or failed, the rest is pending and the next run
on the same store continues there.
"""

from __future__ import annotations

import argparse
import collections
import json
import logging
import math
import os
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from garment_ops.dataset import store as S
from garment_ops.dataset.info import summary as store_summary
from garment_ops.dataset.config import BuildConfig, load_config
from garment_ops.errors import GarmentError

from .resources import task_resources
from .tracking import artifact_location, flatten

log = logging.getLogger("garment.build")

REPO = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------- the Ray task

_WORKER: dict = {}


def _worker_draper(config: BuildConfig):
    """This process's warm Draper (built on first use, kept for later tasks)."""
    from garment_ops.dataset.pipeline import drape_settings
    from garment_ops.drape import Draper

    key = repr(drape_settings(config))
    if _WORKER.get("key") != key:
        d = Draper(drape_settings(config))
        _WORKER.update(key=key, draper=d, compile_s=d.warm_up())
    return _WORKER["draper"]


def simulate_sample(config_dict: dict, url: str, garment_type: str, index: int) -> dict:
    """Body of the Ray task: build sample ``index`` of ``garment_type`` into the store."""
    from garment_ops.dataset.config import from_dict
    from garment_ops.dataset.pipeline import build_sample

    t0, c0 = time.perf_counter(), time.process_time()
    config = from_dict(config_dict)
    warm = "draper" in _WORKER
    draper = _worker_draper(config)
    startup = time.perf_counter() - t0
    grp = S.open_root(url, "r+", config.storage_options)[garment_type]
    out = build_sample(config, draper, grp, garment_type, index)
    out["seconds"]["worker_start"] = 0.0 if warm else startup
    out["seconds"]["task"] = time.perf_counter() - t0
    out["seconds"]["cpu"] = time.process_time() - c0  # below "task" when other processes take the core
    out["pid"] = os.getpid()
    return out


# ---------------------------------------------------------------- progress


class Progress:
    """Samples done and failed, rate and ETA: a tqdm bar in a terminal,
    a log line every ``interval`` seconds otherwise (job logs)."""

    def __init__(self, total: int, already: int, interval: float, tty: bool | None = None, name: str = "build",
                 labels: tuple = ("ok", "failed")):
        self.total, self.already, self.interval = total, already, interval
        self.name, self.labels = name, labels
        self.ok = self.failed = 0
        self.reasons: collections.Counter = collections.Counter()
        self.t0 = time.monotonic()
        self.last = self.t0
        tty = sys.stderr.isatty() if tty is None else tty
        self.bar = None
        if tty:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="sample", desc=name, dynamic_ncols=True)

    @property
    def done(self) -> int:
        return self.ok + self.failed

    def rate_per_min(self) -> float:
        dt = time.monotonic() - self.t0
        return 60.0 * self.done / dt if dt > 0 else 0.0

    def eta_s(self) -> float:
        r = self.rate_per_min() / 60.0
        return (self.total - self.done) / r if r > 0 else math.inf

    def line(self) -> str:
        eta = self.eta_s()
        eta_txt = "?" if not math.isfinite(eta) else _hms(eta)
        return (f"{self.name}: {self.done}/{self.total} this run ({self.labels[0]} {self.ok}, {self.labels[1]} {self.failed}), "
                f"{self.already} done before; {self.rate_per_min():.1f} samples/min, ETA {eta_txt}")

    def update(self, status: str, reason: str | None) -> None:
        if status == "ok":
            self.ok += 1
        else:
            self.failed += 1
            self.reasons[reason or "?"] += 1
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix({self.labels[0]: self.ok, self.labels[1]: self.failed}, refresh=False)

    def tick(self, force: bool = False) -> None:
        now = time.monotonic()
        if self.bar is None and (force or now - self.last >= self.interval):
            self.last = now
            print(self.line(), file=sys.stderr, flush=True)  # stdout stays for --json

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _hms(s: float) -> str:
    s = int(s)
    return f"{s // 3600}h{(s % 3600) // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


# ---------------------------------------------------------------- MLflow


class Tracker:
    """One MLflow run per build (a resumed build with the same config continues its run)."""

    def __init__(self, uri: str | None, experiment: str):
        self.uri = uri
        self.experiment = experiment
        self.run_id: str | None = None
        self.step = 0

    @property
    def on(self) -> bool:
        return self.uri is not None

    def start(self, config: BuildConfig, url: str, code_version: str, previous: dict | None) -> None:
        if not self.on:
            return
        os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
        import mlflow

        mlflow.set_tracking_uri(self.uri)
        exp = mlflow.get_experiment_by_name(self.experiment)
        if exp is None:
            loc = artifact_location(self.uri)
            try:
                mlflow.create_experiment(self.experiment, artifact_location=loc)
            except Exception:  # another build created it meanwhile  # noqa: BLE001
                pass
            exp = mlflow.get_experiment_by_name(self.experiment)
        params = flatten(config.to_dict())
        params["mlflow_uri"] = self.uri  # the resolved one
        if previous and previous.get("mlflow_uri") == self.uri and previous.get("config") == flatten(config.to_dict()):
            try:
                mlflow.start_run(run_id=previous["run_id"])
                self.run_id = previous["run_id"]
                self.step = int(previous.get("step", 0))
                mlflow.set_tag("resumed", "true")
                return
            except Exception:  # the run is gone: start a new one  # noqa: BLE001
                pass
        run = mlflow.start_run(experiment_id=exp.experiment_id, run_name=f"{config.name}-{time.strftime('%Y%m%d-%H%M%S')}")
        self.run_id = run.info.run_id
        mlflow.log_params(params)
        mlflow.set_tags({"store": url, "code_version": code_version, "kind": "dataset-build"})

    def metrics(self, values: dict) -> None:
        if not self.on or self.run_id is None:
            return
        import mlflow

        self.step += 1
        mlflow.log_metrics({k: float(v) for k, v in values.items() if v is not None and math.isfinite(float(v))},
                           step=self.step)

    def finish(self, url: str, storage_options: dict, summary: dict, status: str) -> None:
        """Log the contact sheet (skipped when interrupted: ``ray job stop`` gives
        seconds before SIGKILL), the failures and the summary; end the run."""
        if not self.on or self.run_id is None:
            return
        import mlflow

        from garment_ops.dataset.review import contact_sheet, failures

        with tempfile.TemporaryDirectory() as tmp:
            d = Path(tmp)
            if status == "FINISHED" and contact_sheet(url, d / "contact_sheet.png", n=8, storage_options=storage_options):
                mlflow.log_artifact(str(d / "contact_sheet.png"))
            (d / "failures.json").write_text(json.dumps(failures(url, storage_options), indent=1))
            (d / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
            mlflow.log_artifact(str(d / "failures.json"))
            mlflow.log_artifact(str(d / "summary.json"))
        mlflow.end_run(status=status)


def resolve_mlflow_uri(config: BuildConfig, url: str) -> str | None:
    """The tracking URI: the config's; "off" disables; default: sqlite next to a local store."""
    uri = config.mlflow_uri
    if uri in ("off", "none", ""):
        return None
    if uri is None:
        if S.is_remote(url):
            log.warning("no mlflow_uri for a remote store: MLflow logging is off")
            return None
        return "sqlite:///" + str(Path(url).parent / "mlflow.db")
    if uri.startswith("sqlite:///") and not uri.startswith("sqlite:////"):
        raise GarmentError(f"mlflow_uri {uri} is relative: give an absolute sqlite:////path/mlflow.db")
    return uri


# ---------------------------------------------------------------- the driver


def code_version() -> str:
    import subprocess

    import garment_ops

    v = garment_ops.__version__
    try:
        sha = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        if sha:
            v += f"+g{sha}" + (".dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return os.environ.get("GARMENT_CODE_VERSION", v)


@dataclass
class BuildReport:
    """What one build invocation did."""

    store: str
    status: str
    """"finished" or "interrupted"."""
    submitted: int = 0
    ok: int = 0
    failed: int = 0
    skipped: int = 0
    reasons: dict = field(default_factory=dict)
    wall_s: float = 0.0
    cpus: float = 0.0
    seconds: dict = field(default_factory=dict)
    """Sums over tasks, wall seconds: spec, drape, compile, sketch, write, worker_start, task;
    CPU seconds: drape_cpu (the drapes', what their budgets count) and cpu (the whole tasks')."""
    run_id: str | None = None
    summary: dict = field(default_factory=dict)

    def shares(self) -> dict:
        """Share of the workers' wall time (cpus x wall) by phase; "outside" is
        everything but drape (incl. kernel compile) and sketch rendering."""
        busy = max(self.cpus, 1.0) * self.wall_s if self.wall_s > 0 else 0.0
        if busy <= 0:
            return {}
        s = self.seconds
        sim = s.get("drape", 0.0) + s.get("compile", 0.0) + s.get("worker_start", 0.0)
        render = s.get("sketch", 0.0)
        return {"simulation": sim / busy, "rendering": render / busy, "spec": s.get("spec", 0.0) / busy,
                "store_writes": s.get("write", 0.0) / busy, "outside_sim_render": 1.0 - (sim + render) / busy}

    def to_dict(self) -> dict:
        d = dict(self.__dict__)
        d["shares"] = self.shares()
        d["samples_per_min"] = 60.0 * (self.ok + self.failed) / self.wall_s if self.wall_s > 0 else 0.0
        return d


def _init_ray(address: str | None, workers: int | None):
    """Connect to a cluster (address or RAY_ADDRESS) or start an embedded one. Returns True if we started it."""
    import ray

    if ray.is_initialized():
        return False
    addr = address or os.environ.get("RAY_ADDRESS")
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if addr:
        ray.init(address=addr, log_to_driver=True)
    else:
        # "local": never attach to another cluster that happens to run on this machine
        ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=True)
    return True


class _Stop(Exception):
    pass


def run_build(config: BuildConfig, *, address: str | None = None, tty: bool | None = None,
              max_inflight: int | None = None) -> BuildReport:
    """Create or grow the store, simulate every pending sample on Ray, log to MLflow.

    The build holds the store's lease (:mod:`garment_ops.dataset.lease`) from
    before the store is created until it returns: a second driver on the same
    store is refused, naming this one."""
    from garment_ops.dataset import lease as L

    url = S.normalise_url(config.store)
    config = config.replace(store=url)
    lease = L.acquire(url, f"garment dataset build {config.name!r}", config.storage_options)
    try:
        return _run_build(config, url, lease, address=address, tty=tty, max_inflight=max_inflight)
    finally:
        lease.release()


def _run_build(config: BuildConfig, url: str, lease, *, address: str | None, tty: bool | None,
               max_inflight: int | None) -> BuildReport:
    import numpy as np
    import ray

    version = code_version()
    S.refuse_if_resketching_at(url, config.storage_options)  # a half-resketched type mixes framings
    before = S.prepare(config, url, version, config.storage_options)
    root = S.open_root(url, "r+", config.storage_options)
    todo, already = [], 0
    for t in config.garment_types:
        status, _, _, bad = S.read_status_robust(root[t])
        status, bad = status[: config.samples_per_type], bad[: config.samples_per_type]
        if bad.any():
            raise GarmentError(f"the store at {url} is damaged: {int(bad.sum())} {t} sample(s) cannot be read "
                               f"(garment dataset verify {url} --repair marks them for rebuilding)")
        already += int((status != S.PENDING).sum())
        todo += [(int(i), t) for i in np.flatnonzero(status == S.PENDING)]
    todo.sort()  # interleave the types: index-major
    log.info("store %s: %s allocated before, %d finished, %d to build", url, before, already, len(todo))

    own_ray = _init_ray(address, config.workers)  # only a Ray this build started is shut down by it
    cpus = float(ray.cluster_resources().get("CPU", 1.0))
    config, resources = task_resources(config, ray.cluster_resources())  # device resolved; num_cpus, num_gpus
    tracker = Tracker(resolve_mlflow_uri(config, url), config.mlflow_experiment)
    previous = dict(root.attrs).get("mlflow")
    tracker.start(config, url, version, previous)
    if tracker.run_id:
        S.update_root_attrs(url, {"mlflow": {"run_id": tracker.run_id, "mlflow_uri": tracker.uri,
                                            "config": flatten(config.to_dict()), "step": tracker.step}},
                            config.storage_options)

    task = ray.remote(simulate_sample).options(
        **resources, max_retries=config.max_task_retries, retry_exceptions=[OSError], name="simulate_sample")
    cfg_ref = ray.put(config.to_dict())
    hard_timeout = config.hard_timeout_s or default_hard_timeout(config.time_budget_s)
    watch_every = min(30.0, hard_timeout / 2.0)
    limit = max_inflight or max(2, int(2 * cpus))
    report = BuildReport(store=url, status="finished", cpus=min(cpus, max(1, len(todo))))
    seconds: collections.Counter = collections.Counter()
    progress = Progress(len(todo), already, config.progress_interval_s, tty)
    queue = collections.deque(todo)
    inflight: dict = {}

    def record_failure(t: str, i: int, reason: str) -> None:
        grp = root[t]
        if int(grp["status"][i]) == S.PENDING:
            from garment_ops.dataset.samples import SampleRecord, write_sample
            from garment_ops.dataset.specs import sample_seed

            write_sample(grp, i, SampleRecord(S.FAILED, reason, sample_seed(config.seed, t, i)))
        report.failed += 1
        report.reasons[reason] = report.reasons.get(reason, 0) + 1
        progress.update("failed", reason)

    old_term = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):  # ray job stop sends SIGTERM: stop like Ctrl-C
        raise KeyboardInterrupt

    in_main = _in_main_thread()
    if in_main:
        signal.signal(signal.SIGTERM, on_term)
    t0 = time.monotonic()
    last_metrics = last_watch = t0
    try:
        while queue or inflight:
            while queue and len(inflight) < limit:
                i, t = queue.popleft()
                inflight[task.remote(cfg_ref, url, t, i)] = (t, i, time.time(), False)
                report.submitted += 1
            ready, _ = ray.wait(list(inflight), num_returns=1, timeout=1.0)
            for ref in ready:
                t, i, _, _ = inflight.pop(ref)
                try:
                    res = ray.get(ref)
                except ray.exceptions.TaskCancelledError:
                    record_failure(t, i, "hard_timeout")
                    continue
                except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError,
                        ray.exceptions.ObjectLostError, ray.exceptions.OwnerDiedError):
                    record_failure(t, i, "worker_lost")
                    continue
                except ray.exceptions.RayTaskError as exc:
                    log.error("sample %s %d raised: %s", t, i, str(exc).splitlines()[-1] if str(exc) else exc)
                    record_failure(t, i, "task_error")
                    continue
                if res.get("skipped"):
                    report.skipped += 1
                for k, v in res.get("seconds", {}).items():
                    seconds[k] += float(v)
                if res["status"] == "ok":
                    report.ok += 1
                else:
                    report.failed += 1
                    report.reasons[res["reason"]] = report.reasons.get(res["reason"], 0) + 1
                progress.update(res["status"], res.get("reason"))
            now = time.monotonic()
            if now - last_watch >= watch_every:  # tasks record when they start: a hung one is cancelled
                last_watch = now
                wall = time.time()
                for ref, (t, i, submitted, cancelled) in list(inflight.items()):
                    began = float(root[t]["started_at"][i])  # NaN, or older than this submission: queued
                    if not cancelled and began >= submitted - 5.0 and wall - began > hard_timeout:
                        log.warning("sample %s %d has run %.0f s (> %.0f s): cancelling it", t, i, wall - began,
                                    hard_timeout)
                        ray.cancel(ref, force=True)
                        inflight[ref] = (t, i, submitted, True)
            progress.tick()
            lease.renew()
            if now - last_metrics >= max(5.0, config.progress_interval_s):
                last_metrics = now
                tracker.metrics(_live_metrics(progress, already))
    except KeyboardInterrupt:
        report.status = "interrupted"
        log.warning("interrupted: cancelling %d samples in flight; finished samples are kept", len(inflight))
        for ref in inflight:
            ray.cancel(ref, force=True)
        print("build: interrupted; run the same command again to continue", file=sys.stderr, flush=True)
    except GarmentError:  # the lease was lost: another driver owns the store now
        for ref in inflight:
            ray.cancel(ref, force=True)
        raise
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, old_term)
        progress.close()
        report.wall_s = time.monotonic() - t0
        report.seconds = dict(seconds)
        report.run_id = tracker.run_id
        if report.status == "finished":
            progress.tick(force=True)
        try:
            lease.renew(force=True)
            owned = True
        except GarmentError:  # lost: the store is another driver's now; write nothing more
            owned = False
        if owned:
            report.summary = store_summary(url, config.storage_options, with_size=True)
            S.add_build_record(url, {
                "status": report.status, "started_at": time.time() - report.wall_s, "wall_s": report.wall_s,
                "ok": report.ok, "failed": report.failed, "code_version": version, "mlflow_run_id": tracker.run_id,
                "samples_per_type": config.samples_per_type,
            }, config.storage_options)
            final = _live_metrics(progress, already)
            final.update({f"failed.{k}": v for k, v in report.reasons.items()})
            final.update({f"share.{k}": v for k, v in report.shares().items()})
            final.update({"wall_s": report.wall_s, "cpus": report.cpus,
                          "store_ok": report.summary["totals"]["ok"], "store_failed": report.summary["totals"]["failed"],
                          "store_pending": report.summary["totals"]["pending"]})
            if tracker.run_id:
                tracker.metrics(final)
                prev = dict(S.open_root(url, "r", config.storage_options).attrs).get("mlflow", {})
                S.update_root_attrs(url, {"mlflow": {**prev, "step": tracker.step}}, config.storage_options)
                tracker.finish(url, config.storage_options, report.to_dict(),
                               "FINISHED" if report.status == "finished" else "KILLED")
        lease.release()  # before Ray's shutdown: ``ray job stop`` SIGKILLs a driver after 3 s
        if own_ray:
            ray.shutdown()
    return report


def default_hard_timeout(time_budget_s: float) -> float:
    """Wall seconds after which the driver cancels a task: past the drape's own stop (WALL_FACTOR x budget)."""
    from garment_ops.drape.settings import WALL_FACTOR, WALL_SLACK_S

    return WALL_FACTOR * time_budget_s + 2 * WALL_SLACK_S + 120.0


def _in_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _live_metrics(p: Progress, already: int) -> dict:
    return {"samples_done": p.done, "samples_ok": p.ok, "samples_failed": p.failed,
            "samples_per_min": p.rate_per_min(), "samples_finished_total": already + p.done}


# ---------------------------------------------------------------- command line


def format_summary(s: dict) -> str:
    """A short table of a store summary (``garment dataset info``)."""
    lines = [f"dataset {s['store']}  (seed {s.get('seed')}, {s.get('resolution')} resolution, code {s.get('code_version')})"]
    lines.append(f"{'type':8} {'samples':>8} {'ok':>7} {'failed':>7} {'pending':>8} {'train ok':>9} {'test ok':>8}  failure reasons")
    for t, p in s["types"].items():
        reasons = ", ".join(f"{k} {v}" for k, v in p["failure_reasons"].items()) or "-"
        lines.append(f"{t:8} {p['samples']:>8} {p['ok']:>7} {p['failed']:>7} {p['pending']:>8} "
                     f"{p['split']['train']['ok']:>9} {p['split']['test']['ok']:>8}  {reasons}")
    tot = s["totals"]
    lines.append(f"{'total':8} {tot['samples']:>8} {tot['ok']:>7} {tot['failed']:>7} {tot['pending']:>8}")
    sizes = "; ".join(f"{t} {p['n_vertices']} vertices, {p['sketches_per_drape']} sketches of {p['sketch_size']} px"
                      + (f" ({p['sketch_framing']} framing)" if p.get("sketch_framing") not in (None, "in progress")
                         else " (being resketched)" if p.get("sketch_framing") else "")
                      for t, p in s["types"].items())
    b = s.get("bytes")
    lines.append(f"sizes: {sizes}; store {b / 1e6:.1f} MB" if b is not None else f"sizes: {sizes}")
    if tot.get("unreadable"):
        lines.append(f"unreadable: {tot['unreadable']} sample(s) " + ", ".join(
            f"{t}: {p['unreadable']}" for t, p in s["types"].items() if p.get("unreadable")))
    lines += [f"warning: {w}" for w in s.get("problems", [])]
    if s.get("lease"):
        lines.append(f"in use by: {s['lease']}")
    return "\n".join(lines)


def add_build_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", required=True, metavar="FILE", help="build config (YAML or JSON; see configs/)")
    p.add_argument("--store", metavar="URL", help="override the config's store (a path or an fsspec URL)")
    p.add_argument("--mlflow-uri", metavar="URI", help="override the config's MLflow tracking URI ('off' disables)")
    p.add_argument("--address", metavar="ADDR", help="Ray cluster address (default: RAY_ADDRESS, else start a local Ray)")
    p.add_argument("--samples-per-type", type=int, metavar="N", help="override samples_per_type (growing appends)")
    p.add_argument("--workers", type=int, metavar="N", help="CPUs of the embedded Ray (default: the config's, else all)")
    p.add_argument("--json", action="store_true", help="print the build report as JSON")


def build_from_args(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    config = load_config(args.config, store=args.store, mlflow_uri=args.mlflow_uri,
                         samples_per_type=args.samples_per_type, workers=args.workers)
    report = run_build(config, address=args.address)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2, default=str))
    else:
        d = report.to_dict()
        print(f"build {report.status}: {report.ok} ok, {report.failed} failed this run in {report.wall_s:.0f} s "
              f"({d['samples_per_min']:.1f} samples/min on {report.cpus:g} CPUs)")
        print(format_summary(report.summary))
        if report.run_id:
            uri = resolve_mlflow_uri(config, report.store)
            print(f"MLflow run {report.run_id}: review it with  mlflow ui --backend-store-uri {uri} --host 127.0.0.1")
    return 0 if report.status == "finished" else 130


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m workflows.build_dataset", description=__doc__.split("\n\n")[0])
    add_build_args(p)
    args = p.parse_args(argv)
    try:
        return build_from_args(args)
    except GarmentError as exc:
        from garment_ops.limits import one_line

        print(f"build_dataset: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:  # the environment: a full device, permissions
        print(f"build_dataset: error: {exc.strerror or exc}" + (f": {exc.filename}" if exc.filename else ""),
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # before the build loop (connecting, creating the store)
        print("build_dataset: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
