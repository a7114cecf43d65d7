"""Reading user files (``--params`` JSON, build configs) and typed-in values
(``--betas`` text) totally: every way an input can be bad ends in one
:class:`~garment_ops.errors.GarmentError`.

Size, encoding, syntax and nesting depth are checked here, so no caller sees a
``UnicodeDecodeError``, a ``RecursionError`` or a 3 MB error message.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from garment_ops.errors import GarmentError, ParameterError
from garment_ops.limits import MAX_JSON_BYTES, MAX_JSON_DEPTH


def read_text(path: str | Path, what: str, max_bytes: int = MAX_JSON_BYTES) -> str:
    """The UTF-8 text of a small file, or GarmentError (missing, a directory,
    unreadable, larger than ``max_bytes``, not UTF-8)."""
    p = Path(path)
    try:
        if p.is_dir():
            raise GarmentError(f"{what}: {p} is a directory, not a file")
        size = p.stat().st_size
        if size > max_bytes:
            raise GarmentError(f"{what}: {p} is {size / 2**20:.1f} MiB, more than the {max_bytes // 2**20} MiB accepted")
        with open(p, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise GarmentError(f"{what}: no such file: {p}") from None
    except OSError as exc:
        raise GarmentError(f"{what}: cannot read {p}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:  # a file that grew, or /dev/zero
        raise GarmentError(f"{what}: {p} is more than the {max_bytes // 2**20} MiB accepted")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise GarmentError(f"{what}: {p} is not UTF-8 text (byte {exc.start})") from None
    return text.removeprefix("\ufeff")


def check_depth(obj: Any, what: str, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """``obj`` unchanged, or GarmentError when lists/dicts nest deeper than ``max_depth``.
    Iterative, and each container is visited once (YAML aliases cannot make it exponential)."""
    seen: set[int] = set()
    stack = [(obj, 1)]
    while stack:
        x, d = stack.pop()
        if isinstance(x, (dict, list, tuple)):
            if d > max_depth:
                raise GarmentError(f"{what}: nested deeper than {max_depth} levels")
            if id(x) in seen:
                continue
            seen.add(id(x))
            items = x.values() if isinstance(x, dict) else x
            stack.extend((v, d + 1) for v in items)
    return obj


def parse_json(text: str, what: str, source: str = "") -> Any:
    """JSON text -> value, or GarmentError (syntax, nesting, non-finite constants are allowed as JSON has them)."""
    where = f" {source}" if source else ""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise GarmentError(f"{what}:{where} is not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise GarmentError(f"{what}:{where} nested deeper than {MAX_JSON_DEPTH} levels") from None
    return check_depth(data, what)


def parse_yaml(text: str, what: str, source: str = "") -> Any:
    """YAML text -> value (safe loader, no aliases), or GarmentError."""
    try:
        import yaml
    except ImportError:  # pragma: no cover - PyYAML comes with the workflow extra
        raise GarmentError("YAML configs need PyYAML (pip install 'garment-ops[workflow]')") from None

    class _Loader(yaml.SafeLoader):
        def compose_node(self, parent, index):  # anchors and aliases: not needed in a config
            if self.check_event(yaml.events.AliasEvent):
                raise yaml.composer.ComposerError(None, None, "YAML aliases are not accepted", self.peek_event().start_mark)
            return super().compose_node(parent, index)

    where = f" {source}" if source else ""
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        msg = " ".join(str(exc).split())
        raise GarmentError(f"{what}:{where} is not valid YAML: {msg[:200]}") from None
    except RecursionError:
        raise GarmentError(f"{what}:{where} nested deeper than {MAX_JSON_DEPTH} levels") from None
    return check_depth(data, what)


def parse_betas(text: str) -> list[float]:
    """'b1,...,b10' -> list of floats (validated later); ParameterError on junk."""
    parts = [s.strip() for s in text.split(",") if s.strip()]
    values = []
    for i, s in enumerate(parts):
        try:
            values.append(float(s))
        except ValueError:
            raise ParameterError(f"--betas: value {i} ({s!r}) is not a number") from None
    return values


def betas_from_text(text: str):
    """'b1,...,b10' -> validated betas, (10,) float64 (within the body model's bounds);
    ParameterError naming ``--betas`` on junk, a wrong count or a value out of bounds."""
    from garment_ops.body import NUM_BETAS, validate_betas

    values = parse_betas(text)
    if len(values) != NUM_BETAS:
        raise ParameterError(f"--betas: expected {NUM_BETAS} comma-separated values, got {len(values)}")
    return validate_betas(values)
