"""garment_ops.body: a 10-d shape space of adult women in a fixed A-pose.

Derived from anny (MakeHuman-based, Apache-2.0/CC0) by ``scripts/build_body_basis.py``;
the basis ships as ``data/body_basis.npz`` and is read lazily on first use, so
evaluating a body needs only numpy and takes milliseconds.

Conventions: metres, z up, front is -y, +x is the model's left, the lowest vertex
at z = 0; arms 45 deg below horizontal. B ~ N(0, I) over the sampled population,
valid in the box |B_i| <= BETA_BOUND.

    >>> from garment_ops.body import make_body, measure
    >>> body = make_body()            # the mean body
    >>> measure(body).height_cm       # doctest: +SKIP
"""

from __future__ import annotations

from garment_ops.io import write_obj

from .basis import BodyBasis, load_basis
from .measurements import Measurements, girth_at, measure
from .model import (
    BETA_BOUND,
    NUM_BETAS,
    Body,
    collision_proxy,
    make_body,
    sample_betas,
    validate_betas,
)

__all__ = [
    "BETA_BOUND",
    "NUM_BETAS",
    "Body",
    "BodyBasis",
    "Measurements",
    "collision_proxy",
    "girth_at",
    "load_basis",
    "make_body",
    "measure",
    "sample_betas",
    "validate_betas",
    "write_obj",
]
