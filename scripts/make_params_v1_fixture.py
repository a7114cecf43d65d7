"""Write tests/data/params_v1_patterns.npz: patterns of parameter definition 1, for the migration test.

Run with a checkout of definition 1 (a4001bb) first on the path, so its pattern code builds them:

    PYTHONPATH=/path/to/a4001bb python scripts/make_params_v1_fixture.py tests/data/params_v1_patterns.npz

Per type: a few parameter sets (sampled, with the re-defined ones at the ends of their old
ranges, where they were clamped) on sampled bodies; stores names, values, betas and each
pattern's coarse template mesh (rest_cm, float64).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np

ENDS = {
    "kimono": [{"sleeve_length": 0.2}, {"sleeve_length": 0.75}, {}],
    "shirt": [{"neck_width": 0.32, "armhole_depth": 0.11}, {"neck_width": 0.55, "armhole_depth": 0.16}, {}],
    "skirt": [{"hip_ease": 0.04, "gather": 1.6}, {"hip_ease": 0.25, "gather": 1.0}, {"hip_ease": 0.12, "gather": 1.45}, {}],
}


def main() -> int:
    from garment_ops.body import make_body, measure, sample_betas
    from garment_ops.patterns import make_sample, sample_params
    from garment_ops.patterns import params as P

    rng = np.random.default_rng(19)
    out = {}
    for t, ends in ENDS.items():
        vals, bets, meshes = [], [], []
        for e in ends:
            b = sample_betas(rng)
            p = dataclasses.replace(sample_params(t, rng), **e)
            meshes.append(make_sample(t, p, measure(make_body(b)), resolution="coarse").mesh.rest_cm)
            vals.append(P.to_vector(p))
            bets.append(b)
        out[f"{t}/names"] = np.array(P.names(type(p)))
        out[f"{t}/values"], out[f"{t}/betas"], out[f"{t}/rest_cm"] = np.array(vals), np.array(bets), np.array(meshes)
    np.savez_compressed(sys.argv[1], **out)
    print(f"wrote {sys.argv[1]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
