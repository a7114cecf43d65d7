"""A lease on a dataset store: one driver (build, or ``verify --repair``) at a time.

The lease lives next to the store, in ``<store>.lease/`` (local disk or any
fsspec file system: S3, GCS, ...), as one claim file per claimant, written
once, and a heartbeat file that its holder rewrites every
:data:`~garment_ops.limits.LEASE_RENEW_S`:

1. look: a live claim by someone else (its heartbeat is younger than the TTL)
   refuses us, naming its holder; stale claims are removed. A claim is stale
   when its heartbeat is older than the TTL, or at once when its holder was a
   process on this host that no longer runs (a SIGKILLed driver: ``ray job
   stop`` kills a driver that takes longer than ``RAY_JOB_STOP_WAIT_TIME_S``,
   3 s by default, to shut down);
2. write our claim and heartbeat;
3. after :data:`~garment_ops.limits.LEASE_SETTLE_S`, look again: the oldest
   live claim (by the file system's modification time, ties by id) holds the
   lease; a later claimant withdraws and is refused.

Object stores have no atomic create-if-absent that fsspec exposes everywhere,
but they do have strongly consistent listings and a single clock for
modification times, which is all this needs. A holder whose claim has vanished
(it stalled past the TTL and another driver took over) learns it at its next
:meth:`Lease.renew` and stops. Pure: fsspec only.
"""

from __future__ import annotations

import json
import os
import socket
import time
import uuid
from dataclasses import dataclass, field

from garment_ops.errors import GarmentError
from garment_ops.limits import LEASE_RENEW_S, LEASE_SETTLE_S, LEASE_TTL_S


class LeaseHeld(GarmentError):
    """Another driver holds the store's lease."""


def lease_ttl_s() -> float:
    """The TTL: LEASE_TTL_S, or GARMENT_LEASE_TTL_S from the environment (tests)."""
    try:
        return float(os.environ.get("GARMENT_LEASE_TTL_S", LEASE_TTL_S))
    except ValueError:
        return LEASE_TTL_S


def _fs(url: str, storage_options: dict | None):
    import fsspec

    from .store import is_remote, normalise_url

    target = normalise_url(url).rstrip("/") + ".lease"
    if is_remote(url):
        fs, path = fsspec.core.url_to_fs(target, **(storage_options or {}))
    else:
        fs, path = fsspec.filesystem("file"), target
    return fs, path


def _mtime(info: dict) -> float:
    for k in ("mtime", "LastModified", "last_modified", "updated", "created"):
        v = info.get(k)
        if v is None:
            continue
        if hasattr(v, "timestamp"):
            return float(v.timestamp())
        try:
            return float(v)
        except (TypeError, ValueError):
            continue
    return 0.0


def describe(holder: dict) -> str:
    started = holder.get("started_at")
    when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(started)) if isinstance(started, (int, float)) else "?"
    return (f"{holder.get('what', 'a driver')} (pid {holder.get('pid', '?')} on {holder.get('host', '?')}, "
            f"since {when})")


@dataclass
class Lease:
    """A held lease (from :func:`acquire`); renew it often, release it at the end."""

    url: str
    storage_options: dict | None
    id: str
    holder: dict
    ttl_s: float
    last_renew: float = field(default=0.0)

    def _paths(self):
        fs, base = _fs(self.url, self.storage_options)
        return fs, f"{base}/{self.id}.claim", f"{base}/{self.id}.beat"

    def renew(self, force: bool = False) -> None:
        """Rewrite the heartbeat when it is due; LeaseHeld when the claim is gone."""
        now = time.monotonic()
        if not force and now - self.last_renew < min(LEASE_RENEW_S, self.ttl_s / 3.0):
            return
        fs, claim, beat = self._paths()
        if not fs.exists(claim):
            raise LeaseHeld(f"lost the lease on {self.url}: another driver took it over (this one stalled longer "
                            f"than {self.ttl_s:.0f} s)")
        fs.pipe_file(beat, json.dumps({"at": time.time()}).encode())
        self.last_renew = now

    def release(self) -> None:
        fs, claim, beat = self._paths()
        for p in (beat, claim):
            try:
                fs.rm_file(p)
            except (FileNotFoundError, OSError):
                pass
        try:  # the lease folder goes with its last claim
            base = claim.rsplit("/", 1)[0]
            if not fs.ls(base):
                fs.rmdir(base)
        except (FileNotFoundError, OSError):
            pass


def _holder_gone(holder: dict) -> bool:
    """True when ``holder`` was a process on this host that no longer runs (or is a
    zombie). Another host's holder, or an unreadable claim, is never gone by this test."""
    pid = holder.get("pid")
    if holder.get("host") != socket.gethostname() or not isinstance(pid, int) or pid <= 0:
        return False
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:  # EPERM: it runs, as another user
        return False
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            state = f.read().rsplit(b")", 1)[-1].split()[0]
        return state in (b"Z", b"X")
    except (OSError, IndexError):
        return False


def _claims(fs, base: str, ttl: float, now_fs: float) -> tuple[list, list]:
    """(live claims sorted oldest first as (mtime, id, holder), stale claim ids)."""
    try:
        entries = fs.ls(base, detail=True)
    except FileNotFoundError:
        return [], []
    by_id: dict = {}
    for e in entries:
        name = e["name"].rstrip("/").rsplit("/", 1)[-1]
        stem, _, kind = name.rpartition(".")
        if kind in ("claim", "beat"):
            by_id.setdefault(stem, {})[kind] = e
    live, stale = [], []
    for cid, parts in by_id.items():
        if "claim" not in parts:
            stale.append(cid)
            continue
        beat = _mtime(parts.get("beat", parts["claim"]))
        if now_fs - beat > ttl:
            stale.append(cid)
            continue
        try:
            holder = json.loads(fs.cat_file(parts["claim"]["name"]))
        except Exception:  # noqa: BLE001 - a claim being written, or garbage: still a claim
            holder = {}
        if _holder_gone(holder):
            stale.append(cid)
            continue
        live.append((_mtime(parts["claim"]), cid, holder))
    live.sort(key=lambda c: (c[0], c[1]))
    return live, stale


def _fs_now(fs, base: str) -> float:
    """The file system's clock: the modification time of a file written now."""
    probe = f"{base}/now-{uuid.uuid4().hex}.tmp"
    fs.pipe_file(probe, b"")
    try:
        return _mtime(fs.info(probe))
    finally:
        try:
            fs.rm_file(probe)
        except OSError:
            pass


def acquire(url: str, what: str, storage_options: dict | None = None, settle_s: float | None = None) -> Lease:
    """Take the lease on the store at ``url`` or raise :class:`LeaseHeld` naming its holder.
    ``what`` describes us to a refused rival (e.g. "garment dataset build")."""
    from .store import not_writable

    ttl = lease_ttl_s()
    settle = LEASE_SETTLE_S if settle_s is None else settle_s
    fs, base = _fs(url, storage_options)
    me = uuid.uuid4().hex
    holder = {"id": me, "what": what, "pid": os.getpid(), "host": socket.gethostname(), "started_at": time.time()}
    try:
        fs.makedirs(base, exist_ok=True)
        now = _fs_now(fs, base)
        live, stale = _claims(fs, base, ttl, now)
        for cid in stale:
            for kind in ("beat", "claim"):
                try:
                    fs.rm_file(f"{base}/{cid}.{kind}")
                except OSError:
                    pass
        if live:
            raise LeaseHeld(f"the store {url} is in use by {describe(live[0][2])}; wait for it to finish "
                            f"(a killed driver's lease expires {ttl:.0f} s after its last heartbeat)")
        fs.pipe_file(f"{base}/{me}.claim", json.dumps(holder).encode())
        fs.pipe_file(f"{base}/{me}.beat", b"{}")
        lease = Lease(url, storage_options, me, holder, ttl, last_renew=time.monotonic())
        time.sleep(settle)
        live, _ = _claims(fs, base, ttl, _fs_now(fs, base))
        if not live or live[0][1] != me:
            lease.release()
            other = next((h for _, cid, h in live if cid != me), {})
            raise LeaseHeld(f"the store {url} is in use by {describe(other)}; wait for it to finish")
        return lease
    except PermissionError as exc:
        raise not_writable(url, exc) from None
    except OSError as exc:
        import errno

        if exc.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
            raise not_writable(url, exc) from None
        raise


def holder_of(url: str, storage_options: dict | None = None) -> dict | None:
    """The live holder of the store's lease, or None (read-only: for ``dataset info``)."""
    try:
        fs, base = _fs(url, storage_options)
        live, _ = _claims(fs, base, lease_ttl_s(), time.time())
    except Exception:  # noqa: BLE001 - info must not fail because the lease cannot be listed
        return None
    return live[0][2] if live else None
