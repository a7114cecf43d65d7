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
    """A benchmark's ``main()``, with a BaselineError as one line on stderr and exit status 2."""
    import sys

    try:
        return main()
    except BaselineError as exc:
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
