"""argparse types shared by the subcommands."""

from __future__ import annotations

import argparse

from garment_ops.errors import ParameterError
from garment_ops.limits import check_seed


def seed_arg(text: str) -> int:
    """argparse ``type`` of every seed option: an integer in [0, 2^63-1]."""
    try:
        return check_seed(text, "a seed")
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
