"""Do sketches keep their garment's scale? Ink extent against drape extent per type.

    python benchmarks/bench_framing.py STORE [STORE ...] [--n 200] [--json]

For the first ``--n`` ok drapes of each type: the height and width of the clean sketch's
ink (pixels with grey < 128) against the height (z) and width (x) of the stored drape
(metres): the Pearson correlation of each pair and the median pixels per metre. The body
framing gives ~140 px/m and a correlation near 1; the fit framing scales each drawing to a
fixed diagonal, so its ink size follows the garment's aspect, not its size.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout


def _extent(mask: np.ndarray) -> np.ndarray:
    """(n, L) bool -> (n,) last - first True index (0 when none)."""
    any_ = mask.any(1)
    first = mask.argmax(1)
    last = mask.shape[1] - 1 - mask[:, ::-1].argmax(1)
    return np.where(any_, last - first, 0)


def measure(url: str, n: int) -> dict:
    from garment_ops.dataset import store as S
    from garment_ops.sketch.identity import describe_framing, identity_of_store, identity_or_legacy

    root = S.open_root(url)
    out = {}
    for t in sorted(root.group_keys()):
        grp = root[t]
        ok = np.flatnonzero(grp["status"][:] == S.OK)[:n]
        if len(ok) < 3:
            continue
        ink = grp["sketches"].oindex[ok, 0] < 128  # (n, S, S)
        v = grp["verts"].oindex[ok]
        h_px, w_px = _extent(ink.any(2)), _extent(ink.any(1))
        h_m = v[..., 2].max(1) - v[..., 2].min(1)
        w_m = v[..., 0].max(1) - v[..., 0].min(1)
        out[t] = {"n": int(len(ok)), "framing": describe_framing(identity_or_legacy(identity_of_store(dict(grp.attrs)))["framing"]),
                  "corr_height": float(np.corrcoef(h_px, h_m)[0, 1]), "corr_width": float(np.corrcoef(w_px, w_m)[0, 1]),
                  "px_per_m": float(np.median(h_px / np.maximum(h_m, 1e-6)))}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stores", nargs="+", help="dataset stores (paths or fsspec URLs)")
    ap.add_argument("--n", type=int, default=200, help="ok drapes per type (default 200)")
    ap.add_argument("--json", action="store_true", help="print JSON")
    a = ap.parse_args(argv)
    res = {u: measure(u, a.n) for u in a.stores}
    if a.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"{'store':34} {'type':7} {'n':>4} {'corr h':>7} {'corr w':>7} {'px/m':>6}  framing")
    for u, types in res.items():
        for t, r in types.items():
            print(f"{Path(u).name:34} {t:7} {r['n']:>4} {r['corr_height']:>7.3f} {r['corr_width']:>7.3f} "
                  f"{r['px_per_m']:>6.1f}  {r['framing']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
