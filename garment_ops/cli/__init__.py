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
from garment_ops.limits import one_line

from . import body as _body
from . import dataset as _dataset
from . import demo as _demo
from . import drape as _drape
from . import learn as _learn
from . import patterns as _patterns
from . import serve as _serve
from . import sketch as _sketch

# The explicit registry of subcommand modules (no lookups by string).
COMMAND_MODULES = (_demo, _patterns, _body, _drape, _sketch, _dataset, _learn, _serve)


class Parser(argparse.ArgumentParser):
    """argparse with its usage errors as one line on stderr (exit 2), like ours.
    Subcommand parsers are of the same class (argparse makes them with type(self))."""

    def error(self, message: str):  # noqa: D102
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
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


def _fail(command: str, message: str) -> int:
    print(f"garment {command}: error: {one_line(message)}", file=sys.stderr)
    return 2


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush of what
    could not be written (a full device, a closed pipe) stays quiet."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command. Bad input and a failing environment (a missing or
    unwritable file, a full device) end as one line on stderr and exit 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    sub = getattr(args, "sketch_command", None) or getattr(args, "dataset_command", None)
    command = f"{args.command} {sub}" if sub else args.command
    try:
        code = int(args.handler(args) or 0)
    except GarmentError as exc:
        return _fail(command, str(exc))
    except BrokenPipeError:
        # the reader (``| head``) went away: not an error of ours
        _silence_stdout()
        sys.stderr.close()
        return 0
    except OSError as exc:  # the environment: permissions, a full or read-only device, a missing file
        _silence_stdout()
        what = exc.strerror or exc.__class__.__name__
        return _fail(command, f"{what}: {exc.filename}" if exc.filename is not None else what)
    except KeyboardInterrupt:
        print(f"garment {command}: interrupted", file=sys.stderr)
        return 130
    try:
        sys.stdout.flush()  # a full device or a closed pipe shows here, not at exit
    except BrokenPipeError:
        _silence_stdout()
        return 0
    except OSError as exc:
        _silence_stdout()
        return _fail(command, f"cannot write the output: {exc.strerror or exc}")
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
