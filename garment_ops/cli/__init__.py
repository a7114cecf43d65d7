"""The ``garment`` command line.

Each subcommand group lives in its own module with a ``register(subparsers)``
function; heavy imports happen inside the handlers, so ``garment --help`` is fast.
Bad input (a :class:`~garment_ops.errors.GarmentError`, a missing file) is
reported as one line on stderr with exit status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

from garment_ops.errors import GarmentError

from . import body as _body
from . import dataset as _dataset
from . import demo as _demo
from . import drape as _drape
from . import learn as _learn
from . import patterns as _patterns
from . import sketch as _sketch

# The explicit registry of subcommand modules (no lookups by string).
COMMAND_MODULES = (_demo, _patterns, _body, _drape, _sketch, _dataset, _learn)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="garment",
        description="Multimodal garment design: sewing patterns, bodies, drapes and sketches.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMAND_MODULES:
        module.register(sub)
    return parser


def emit(summary: str, payload: dict, as_json: bool) -> None:
    """Print a short human summary, or ``payload`` as JSON with ``--json``."""
    if as_json:
        print(json.dumps(payload, indent=2, sort_keys=False))
    else:
        print(summary)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except GarmentError as exc:
        print(f"garment {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"garment {args.command}: error: {exc.strerror}: {exc.filename}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"garment {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader (``| head``) went away: not an error of ours
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
