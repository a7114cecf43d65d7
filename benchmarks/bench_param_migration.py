"""How closely migrated parameters rebuild the patterns their old values built.

Reads ``--n`` ok samples per type from a store of parameter definition 1 (no
``params_version``), builds each sample's pattern with the ``--baseline`` revision's
code from its stored values, and with this checkout's code from the values
:func:`garment_ops.patterns.migrate_params` gives; prints the largest template-vertex
distance between the two (mm), per type. Both at the store's resolution.

Run: .venv/bin/python benchmarks/bench_param_migration.py STORE [--n 50] [--baseline a4001bb] [--json]
     (STORE: e.g. ../shared/datasets/train-v2.zarr, read only)
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

import baseline  # noqa: E402


def build_meshes(inputs: dict, resolution: str) -> dict:
    """{type: (n, V, 2) rest_cm} of {type: (names, (n, d) values, (n, 10) betas)} with
    the garment_ops on sys.path."""
    from garment_ops.body import make_body, measure
    from garment_ops.patterns import make_sample

    out = {}
    for t, (names, values, betas) in inputs.items():
        out[t] = np.stack([
            make_sample(t, dict(zip(names, map(float, v))), measure(make_body(b)), resolution=resolution).mesh.rest_cm
            for v, b in zip(values, betas)
        ])
    return out


def worker(inp: str, out: str) -> None:
    with np.load(inp) as z:
        res = str(z["resolution"])
        types = [str(t) for t in z["types"]]
        inputs = {t: ([str(n) for n in z[f"{t}/names"]], z[f"{t}/values"], z[f"{t}/betas"]) for t in types}
    np.savez(out, **build_meshes(inputs, res))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store", nargs="?", help="a store of definition 1 (read only)")
    ap.add_argument("--n", type=int, default=50, help="ok samples per type (default 50)")
    ap.add_argument("--baseline", default="a4001bb", help="the revision of definition 1 (default a4001bb)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--worker", nargs=2, metavar=("IN", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(*args.worker)
        return 0
    if not args.store:
        ap.error("STORE is required")
    from garment_ops.dataset import store as S
    from garment_ops.patterns import migrate_params

    t0 = time.perf_counter()
    root = S.open_root(S.normalise_url(args.store), "r")
    S.check_root(root, args.store)
    inputs, res = {}, None
    for t in root.group_keys():
        grp = root[t]
        if grp.attrs.get("params_version", 1) != 1:
            print(f"{t}: the store holds definition {grp.attrs['params_version']}, nothing to migrate")
            continue
        res = grp.attrs["resolution"]
        status = np.asarray(grp["status"][:])
        idx = np.flatnonzero(status == S.OK)[: args.n]
        inputs[t] = (list(grp.attrs["param_names"]), np.asarray(grp["params"].oindex[idx, :]),
                     np.asarray(grp["betas"].oindex[idx, :]))
    with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        path, sha = baseline.enter(stack, args.baseline)
        z = {"resolution": res, "types": list(inputs)}
        for t, (names, values, betas) in inputs.items():
            z.update({f"{t}/names": names, f"{t}/values": values, f"{t}/betas": betas})
        np.savez(f"{tmp}/in.npz", **z)
        subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", f"{tmp}/in.npz", f"{tmp}/out.npz"],
                       env=baseline.worker_env(path), cwd=path, check=True)
        with np.load(f"{tmp}/out.npz") as o:
            old = {t: o[t] for t in o.files}
    migrated = {t: (names, migrate_params(t, names, values, betas, 1), betas) for t, (names, values, betas) in inputs.items()}
    new = build_meshes(migrated, res)
    rows = {}
    for t in inputs:
        d = np.linalg.norm(new[t] - old[t], axis=2).max(axis=1) * 10.0  # per sample, mm
        changed = np.abs(migrated[t][1] - inputs[t][1]).max(axis=1) > 1e-12
        rows[t] = {"samples": int(len(d)), "max_mm": float(d.max()), "p95_mm": float(np.percentile(d, 95)),
                   "median_mm": float(np.median(d)), "values_changed": int(changed.sum())}
    wall = time.perf_counter() - t0
    if args.json:
        print(json.dumps({"store": args.store, "baseline": sha, "resolution": res, "types": rows, "wall_s": wall}))
        return 0
    print(f"old patterns ({sha}, stored values) against migrated ones (this checkout), {res} template, {wall:.0f} s")
    print(f"{'type':<8}{'samples':>8}{'values moved':>14}{'max mm':>9}{'p95 mm':>9}{'median mm':>11}")
    for t, r in rows.items():
        print(f"{t:<8}{r['samples']:>8}{r['values_changed']:>14}{r['max_mm']:>9.3f}{r['p95_mm']:>9.3f}{r['median_mm']:>11.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(baseline.run_main(main))
