"""Benchmark helpers: a baseline revision checked out beside this one, and CPU
seconds measured from outside a process (so they work for any revision).

    with baseline.checkout("HEAD~3") as (path, sha):
        ...  # run a worker with PYTHONPATH=path

Used by ``bench_drape.py`` and ``bench_dataset.py --baseline REV``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


class BaselineError(Exception):
    """The baseline revision cannot be checked out (unknown revision, not a git checkout)."""


def _git(*args: str, repo: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)


def resolve(rev: str, repo: Path = REPO) -> str:
    """The commit ``rev`` names (a full sha), or BaselineError."""
    r = _git("rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}", repo=repo)
    if r.returncode != 0 or not r.stdout.strip():
        if _git("rev-parse", "--git-dir", repo=repo).returncode != 0:
            raise BaselineError(f"{repo} is not a git checkout: --baseline needs one")
        raise BaselineError(f"--baseline {rev!r}: no such revision in {repo} (try a commit, a branch or HEAD~N)")
    return r.stdout.strip()


@contextlib.contextmanager
def checkout(rev: str, repo: Path = REPO):
    """Yield (path, short sha) of a temporary detached worktree of ``rev``; it is
    removed afterwards (also on errors and Ctrl-C)."""
    sha = resolve(rev, repo)
    tmp = Path(tempfile.mkdtemp(prefix="gbaseline-"))
    path = tmp / "src"
    r = _git("worktree", "add", "--detach", "--quiet", str(path), sha, repo=repo)
    if r.returncode != 0:
        shutil.rmtree(tmp, ignore_errors=True)
        raise BaselineError(f"git worktree add {sha[:10]} failed: {r.stderr.strip()}")
    try:
        yield path, sha[:7]
    finally:
        _git("worktree", "remove", "--force", str(path), repo=repo)
        shutil.rmtree(tmp, ignore_errors=True)
        _git("worktree", "prune", repo=repo)


def enter(stack: contextlib.ExitStack, rev: str | None) -> tuple[Path, str] | None:
    """:func:`checkout` of ``rev`` held open by ``stack``; None when ``rev`` is None. A bad
    revision raises BaselineError, which :func:`run_main` turns into one line and exit 2."""
    return stack.enter_context(checkout(rev)) if rev else None


def run_main(main) -> int:
    """A benchmark's ``main()``, with a BaselineError or our own GarmentError (bad
    input, e.g. ``--device cuda`` where there is none) as one line on stderr and exit status 2."""
    import sys

    try:
        return main()
    except BaselineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:  # GarmentError is a ValueError of garment_ops
        if not type(exc).__module__.startswith("garment_ops"):
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2


def worker_env(code: Path) -> dict:
    """This environment with PYTHONPATH set to ``code`` alone (so no other
    checkout's garment_ops is imported)."""
    return {**os.environ, "PYTHONPATH": str(code)}


def proc_cpu_seconds(pid: int) -> float:
    """CPU seconds (user + system, all threads) a live process has used so far,
    from /proc/<pid>/stat (Linux)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    # fields[0] is the state (field 3 of proc(5)); utime, stime are fields 14, 15
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def ratio(current: float | None, base: float | None) -> float | None:
    """current / base, or None where either is missing or base is 0."""
    if current is None or base is None or base == 0:
        return None
    return current / base


# ---------------------------------------------------------------- quality side by side

QUALITY_FIGURES = (
    # (key in a drape's quality, label, scale to the printed unit, unit)
    ("seam_gap_m", "seam gap", 1000.0, "mm"),
    ("max_penetration_m", "penetration", 1000.0, "mm"),
    ("inside_fraction", "inside", 100.0, "%"),
    ("strain_p99", "strain p99", 100.0, "%"),
    ("equilibrium_mean_m", "equil. mean", 1000.0, "mm"),
    ("equilibrium_p95_m", "equil. p95", 1000.0, "mm"),
)
"""The quality figures a speed change must not make worse (DrapeResult.quality names;
the equilibrium gate is 5 / 15 mm, see garment_ops.drape.Tolerances)."""


def quality_of(q) -> dict:
    """{key: float} of :data:`QUALITY_FIGURES` from a Quality object or a mapping
    (``quality.<key>`` names of a store's stats are accepted); NaN where absent."""
    out = {}
    for key, *_ in QUALITY_FIGURES:
        v = q.get(key, q.get(f"quality.{key}")) if isinstance(q, dict) else getattr(q, key, None)
        out[key] = float("nan") if v is None else float(v)
    return out


def quality_summary(rows: list[dict]) -> dict:
    """Ok rate and, per figure, the median and worst (largest) over the drapes of
    ``rows`` (each {"ok": bool, "quality": quality_of(...)}); NaN figures skipped."""
    import math
    import statistics

    out = {"n": len(rows), "ok_rate": sum(bool(r["ok"]) for r in rows) / len(rows) if rows else float("nan")}
    for key, *_ in QUALITY_FIGURES:
        vals = [r["quality"][key] for r in rows if math.isfinite(r["quality"].get(key, float("nan")))]
        out[key] = {"median": statistics.median(vals) if vals else None, "max": max(vals) if vals else None}
    return out


def print_quality(table: dict, title: str) -> None:
    """``table``: {group (e.g. a type): {label (a revision): quality_summary}} as one
    table, revisions side by side per group (median, worst in brackets)."""
    print(title)
    head = "".join(f" {lab + ' (' + unit + ')':>20s}" for _, lab, _, unit in QUALITY_FIGURES)
    print(f"{'':8s} {'revision':>12s} {'ok rate':>8s}{head}")
    for group, by_label in table.items():
        for label, s in by_label.items():
            cells = []
            for key, _, scale, _ in QUALITY_FIGURES:
                m, w = s[key]["median"], s[key]["max"]
                cells.append(" " + ("n/a" if m is None else f"{scale * m:.2f} [{scale * w:.2f}]").rjust(20))
            print(f"{group:8s} {label:>12s} {100 * s['ok_rate']:7.0f}%{''.join(cells)}")
    print("(median over the drapes, worst in brackets; ok rate over all drapes; equilibrium gate 5 / 15 mm)")


# ---------------------------------------------------------------- builds (bench_dataset, estimate_build)


def embedded_build(cfg, workers: int, tmp: Path):
    """``run_build(cfg)`` (the code on sys.path) on an embedded Ray of ``workers``
    CPUs with its files under ``tmp``; returns the BuildReport."""
    import ray

    from workflows.build_dataset import run_build

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False,
             _temp_dir=str(tmp / "ray"))
    try:
        return run_build(cfg, tty=False)
    finally:
        ray.shutdown()


def stored_samples(url: str) -> dict:
    """{type: [row]} of a store's finished samples, each row {"ok", "quality"
    (:func:`quality_of`), "drape_cpu_s", "drape_wall_s", "compile_s"}: what each
    sample's task recorded (``drape_cpu_seconds`` is its DrapeResult.cpu_seconds;
    NaN in stores made before that stat existed)."""
    import numpy as np
    import zarr

    from garment_ops.dataset import store as S

    root = zarr.open_group(url, mode="r")
    out: dict = {}
    for t in sorted(root.group_keys()):
        g = root[t]
        names = list(g.attrs["stats_names"])
        status, stats = np.asarray(g["status"][:]), np.asarray(g["stats"][:], np.float64)
        out[t] = []
        for i in np.flatnonzero(status != S.PENDING):
            st = dict(zip(names, stats[i].tolist()))
            out[t].append({"ok": int(status[i]) == S.OK, "quality": quality_of(st),
                           "drape_cpu_s": st.get("drape_cpu_seconds", float("nan")),
                           "drape_wall_s": st.get("drape_seconds", float("nan")),
                           "compile_s": st.get("compile_seconds", float("nan"))})
    return out


def scene(gt: str, i: int, resolution: str):
    """Sample ``i`` of type ``gt`` at ``resolution`` and its body: the seeded pair every drape
    benchmark and every revision it compares draws (sample seed ``i``, body seed ``1000 + i``)."""
    import numpy as np

    from garment_ops.body import make_body, measure, sample_betas
    from garment_ops.patterns import random_sample

    body = make_body(sample_betas(np.random.default_rng(1000 + i)))
    return random_sample(gt, seed=i, measurements=measure(body), resolution=resolution), body


def stop_worker(proc: subprocess.Popen) -> None:
    """End a benchmark's worker process: close its stdin (it exits at end of input), wait 30 s,
    then kill it."""
    if proc.poll() is None:
        proc.stdin.close()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
