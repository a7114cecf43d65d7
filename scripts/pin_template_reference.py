"""Write the pinned reference outlines every template topology is triangulated from.

Each garment type's template is the triangulation of its default pattern on the mean
body (:func:`garment_ops.patterns.template`). Quality Delaunay refinement is chaotic:
moving a reference outline by 1e-15 cm gives another triangulation, so a change to
how a pattern is computed that leaves its default pattern the same up to rounding
(a parameter re-defined, see :mod:`garment_ops.patterns.migrate`) would still change
every store's topology. The outlines are therefore pinned in
``garment_ops/patterns/data/template_reference.npz``, written by this script from the
revision whose topology the stores use (a4001bb and every store before it):

    PYTHONPATH=/path/to/checkout/of/a4001bb python scripts/pin_template_reference.py OUT.npz

Run: python scripts/pin_template_reference.py [OUT] (default: the package's file).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def main() -> int:
    from garment_ops.patterns import GARMENTS, reference_measurements

    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "garment_ops/patterns/data/template_reference.npz"
    m = reference_measurements()
    arrays = {}
    for name, g in GARMENTS.items():
        pattern = g.build(g.params_cls(), m)
        for p in pattern.panels:
            for e in p.edges:
                arrays[f"{name}/{p.name}/{e.name}"] = np.asarray(e.points, np.float64)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **arrays)
    print(f"wrote {len(arrays)} edges to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
