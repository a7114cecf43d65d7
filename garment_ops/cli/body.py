"""``garment body``: write a body of the 10-d shape space and print its measurements."""

from __future__ import annotations

import argparse
from pathlib import Path

from garment_ops.errors import GarmentError, ParameterError
from .common import seed_arg


def register(subparsers) -> None:
    """Add the ``body`` subcommand to the ``garment`` parser."""
    p = subparsers.add_parser(
        "body",
        help="write a body mesh (OBJ, metres) and print its measurements",
        description=(
            "Evaluate the 10-d body shape space (adult women, A-pose, metres, z up, "
            "front -y) and write the mesh as OBJ. Without --betas or --seed: the mean body."
        ),
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--betas",
        nargs="+",
        metavar="B",
        help=(
            "10 shape coordinates, each within +-BETA_BOUND, comma- or space-separated "
            "(--betas 0.5,0,... or --betas -1 0 ...; write --betas=-1,0,... when the first is negative)"
        ),
    )
    src.add_argument("--seed", type=seed_arg, metavar="N", help="sample the betas with numpy's default_rng(N)")
    p.add_argument("--out", required=True, metavar="FILE.obj", help="where to write the mesh")
    p.add_argument("--json", action="store_true", help="print a JSON object instead of a summary")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from garment_ops.body import NUM_BETAS, make_body, measure, sample_betas, validate_betas
    from garment_ops.cli import emit
    from garment_ops.inputs import parse_betas
    from garment_ops.io import write_obj

    if args.betas is not None:
        values = parse_betas(",".join(args.betas))
        if len(values) != NUM_BETAS:
            raise ParameterError(f"--betas: expected {NUM_BETAS} values, got {len(values)}")
        betas = validate_betas(values)
    elif args.seed is not None:
        betas = sample_betas(np.random.default_rng(args.seed))
    else:
        betas = np.zeros(NUM_BETAS)

    out = Path(args.out)
    body = make_body(betas)
    m = measure(body)
    try:
        write_obj(out, body.verts, body.faces)
    except OSError as exc:
        raise GarmentError(f"cannot write {out}: {exc.strerror or exc}") from None

    payload = {"betas": [float(b) for b in betas], "seed": args.seed, "out": str(out)}
    payload.update(m.to_dict())
    payload["verts"] = int(len(body.verts))
    payload["faces"] = int(len(body.faces))
    summary = (
        f"wrote {out} ({len(body.verts)} verts, {len(body.faces)} faces, metres)\n"
        f"height {m.height_cm:.1f} cm, chest {m.chest_cm:.1f}, waist {m.waist_cm:.1f}, "
        f"hip {m.hip_cm:.1f}, arm length {m.arm_length_cm:.1f}, shoulder width {m.shoulder_width_cm:.1f}\n"
        f"neck {m.neck_cm:.1f}, upper arm {m.upper_arm_cm:.1f}, wrist {m.wrist_cm:.1f}; "
        f"heights: shoulder {m.shoulder_z_cm:.1f}, armpit {m.armpit_z_cm:.1f}, waist {m.waist_z_cm:.1f}, "
        f"hip {m.hip_z_cm:.1f}, crotch {m.crotch_z_cm:.1f}, knee {m.knee_z_cm:.1f}"
    )
    emit(summary, payload, args.json)
    return 0
