"""Sample specs: what sample ``i`` of type ``T`` is, from (build seed, T, i) alone.

Each sample has its own seed (stored with it), derived through numpy's
``SeedSequence`` from the build seed, the type and the index; the garment
parameters, the material, the body and the sketch augmentations are drawn from
independent streams of that seed. So a resumed or grown build makes exactly the
samples a single uninterrupted build would, on any worker, in any order.

The split is a hash of (build seed, type, index): each sample has its own
parameter draw and its own body draw, so no parameter vector and no body is
shared between train and test.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from .config import TYPES, BuildConfig

TYPE_CODE = {t: k for k, t in enumerate(TYPES)}
"""Stable integer of each type in seed derivation (never reorder)."""

TRAIN, TEST = 0, 1
SPLITS = ("train", "test")

_STREAM_PARAMS, _STREAM_BODY, _STREAM_SKETCH = 0, 1, 2


def sample_seed(build_seed: int, garment_type: str, index: int) -> int:
    """The seed of one sample: a 63-bit integer from (build seed, type, index)."""
    ss = np.random.SeedSequence(entropy=int(build_seed), spawn_key=(TYPE_CODE[garment_type], int(index)))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def _stream(seed: int, stream: int, *extra: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(entropy=int(seed), spawn_key=(stream, *extra)))


def params_seed(seed: int) -> int:
    """Seed handed to :func:`garment_ops.patterns.random_sample` (parameters and material)."""
    return int(_stream(seed, _STREAM_PARAMS).integers(0, 2**62))


def sample_body_betas(seed: int, config: BuildConfig) -> np.ndarray:
    """(10,) float64 betas of a sample's body."""
    from garment_ops.body import NUM_BETAS, sample_betas

    if config.body.mode == "mean":
        return np.zeros(NUM_BETAS)
    return sample_betas(_stream(seed, _STREAM_BODY)) * float(config.body.scale)


def augment_seeds(seed: int, n: int) -> list[int | None]:
    """Seeds of a drape's ``n`` sketches: None (the clean rendering), then augmented ones."""
    rng = _stream(seed, _STREAM_SKETCH)
    return [None] + [int(s) for s in rng.integers(0, 2**62, size=max(0, n - 1))]


def split_of(build_seed: int, garment_type: str, index: int, test_fraction: float) -> int:
    """TRAIN or TEST, by a hash of (build seed, type, index)."""
    h = hashlib.blake2b(f"{int(build_seed)}:{garment_type}:{int(index)}".encode(), digest_size=8).digest()
    u = int.from_bytes(h, "little") / 2.0**64
    return TEST if u < test_fraction else TRAIN


def splits(build_seed: int, garment_type: str, start: int, stop: int, test_fraction: float) -> np.ndarray:
    """(stop - start,) uint8 split codes of indices [start, stop)."""
    return np.array([split_of(build_seed, garment_type, i, test_fraction) for i in range(start, stop)], np.uint8)


@dataclass(frozen=True)
class SampleSpec:
    """Everything one sample is made of, before the drape."""

    garment_type: str
    index: int
    seed: int
    split: int
    betas: np.ndarray
    """(10,) float64."""
    augment_seeds: tuple
    sample: object
    """The :class:`~garment_ops.patterns.PatternSample`."""
    body: object
    """The :class:`~garment_ops.body.Body`."""


def make_spec(config: BuildConfig, garment_type: str, index: int) -> SampleSpec:
    """Build sample ``index`` of ``garment_type``: body, pattern on that body, sketch seeds."""
    from garment_ops.body import make_body, measure
    from garment_ops.patterns import random_sample

    seed = sample_seed(config.seed, garment_type, index)
    betas = sample_body_betas(seed, config)
    body = make_body(betas)
    sample = random_sample(garment_type, params_seed(seed), measure(body), config.resolution, betas=betas)
    return SampleSpec(
        garment_type, int(index), seed, split_of(config.seed, garment_type, index, config.test_fraction),
        betas, tuple(augment_seeds(seed, config.sketches_per_drape)), sample, body,
    )
