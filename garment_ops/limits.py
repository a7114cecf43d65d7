"""Limits on what garment-ops accepts, in one place.

Every input a user can hand in (a seed, an image, a mesh file, a JSON or YAML
file, a sample count) is bounded here, and each bound is checked *before* the
expensive work it protects (decoding, allocating, looping). The README's
"Limits" section lists the same values. Pure: constants and small checks, no
side effects at import.
"""

from __future__ import annotations

import math
from typing import Any, Iterable

from garment_ops.errors import ParameterError

# ---------------------------------------------------------------- seeds

MAX_SEED = 2**63 - 1
"""Seeds are integers in [0, MAX_SEED] (stored as uint64; numpy needs them >= 0)."""

# ---------------------------------------------------------------- images

MAX_IMAGE_PIXELS = 50_000_000
"""Width x height of an input image (50 MP: a phone photo of a page is 12-48 MP).
Checked from the file's header, before any pixel is decoded."""
MAX_IMAGE_BYTES = 64 * 2**20
"""Size of an input image file (64 MiB)."""
MAX_SKETCH_SIDE = 4096
"""Largest side of a sketch (rendered, normalised, or handed to ``sketch hog``)."""

# ---------------------------------------------------------------- meshes

MAX_MESH_VERTICES = 200_000
"""Vertices of a mesh to sketch (a default-resolution drape has ~3.7k, a body ~13k)."""
MAX_MESH_FACES = 400_000
"""Triangles of a mesh to sketch."""
MAX_MESH_BYTES = 64 * 2**20
"""Size of a mesh file (64 MiB); an OBJ's vertex and face lines are counted before it is parsed."""
MAX_COORDINATE = 1.0e6
"""Largest absolute vertex coordinate, in the mesh's unit (a garment in mm spans ~2e3)."""

# ---------------------------------------------------------------- text inputs

MAX_JSON_BYTES = 4 * 2**20
"""Size of a ``--params`` JSON file or a build config (4 MiB)."""
MAX_JSON_DEPTH = 32
"""Nesting depth of a ``--params`` JSON file or a build config."""
MAX_ECHO_ITEMS = 8
"""An error lists at most this many offending names, then "and N more"."""
MAX_ECHO_CHARS = 60
"""Each echoed name or value is cut to this many characters."""
MAX_MESSAGE_CHARS = 600
"""An error line on stderr is cut to this many characters."""

# ---------------------------------------------------------------- datasets

MAX_SAMPLES_PER_TYPE = 1_000_000
"""Samples per garment type of a build (the paper's is 8,000)."""
MAX_WORKERS = 4096
"""CPUs of an embedded Ray."""
MAX_TIME_BUDGET_S = 86_400.0
"""A sample's drape budget (CPU seconds), and other per-sample durations."""
LEASE_TTL_S = 60.0
"""A build's lease on its store expires this long after its holder's last heartbeat
(a SIGKILLed driver blocks its store for at most this long)."""
LEASE_RENEW_S = 10.0
"""A holder renews its lease this often."""
LEASE_SETTLE_S = 2.0
"""A new claim waits this long, then looks again for an older rival (object stores
order claims by their modification time, which has a resolution of a second)."""
VERIFY_BLOCK = 256
"""``dataset verify`` reads this many samples of an array at a time."""


# ---------------------------------------------------------------- checks


def check_seed(value: Any, what: str = "seed", high: int | None = MAX_SEED) -> int:
    """``value`` as an int in [0, high] (default MAX_SEED; None: no upper bound), or :class:`ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, int):
        try:
            if isinstance(value, str):
                value = int(value.strip(), 10)
            elif isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise ValueError
        except ValueError:
            raise ParameterError(f"{what} must be an integer in [0, 2^63-1], got {clip(value)}") from None
    if value < 0 or (high is not None and value > high):
        bound = "2^63-1" if high == MAX_SEED else str(high)
        raise ParameterError(f"{what} must be an integer in [0, {bound}], got {clip(value)}"
                             if high is not None else f"{what} must be a non-negative integer, got {clip(value)}")
    return int(value)


def check_number(value: Any, what: str, low: float | None = None, high: float | None = None, *,
                 low_open: bool = False, integer: bool = False) -> float | int:
    """A finite number (an int when ``integer``) in [low, high] (``low_open``: (low, high]),
    or :class:`ParameterError` naming ``what``."""
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
        raise ParameterError(f"{what} must be {kind}{_range_text(low, high, low_open)}, got {clip(value)}")
    if not math.isfinite(value):
        raise ParameterError(f"{what} must be a finite number, got {value}")
    if (low is not None and (value < low or (low_open and value == low))) or (high is not None and value > high):
        raise ParameterError(f"{what} must be {kind}{_range_text(low, high, low_open)}, got {clip(value)}")
    return value


def _range_text(low, high, low_open) -> str:
    if low is None and high is None:
        return ""
    if high is None:
        return f" {'>' if low_open else '>='} {low:g}"
    if low is None:
        return f" <= {high:g}"
    return f" in {'(' if low_open else '['}{low:g}, {high:g}]"


def clip(value: Any, n: int = MAX_ECHO_CHARS) -> str:
    """repr(value) cut to ``n`` characters (what an error may echo of user input)."""
    try:
        r = repr(value)
    except Exception:  # noqa: BLE001 - a repr that fails is still echoed as its type
        r = f"<{type(value).__name__}>"
    r = r.replace("\n", " ").replace("\r", " ")
    return r if len(r) <= n else r[: n - 3] + "..."


def echo_names(names: Iterable[Any], limit: int = MAX_ECHO_ITEMS) -> str:
    """"'a', 'b', ... and 12 more": at most ``limit`` names, each clipped."""
    names = list(names)
    shown = ", ".join(clip(str(k)) for k in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def one_line(message: str, n: int = MAX_MESSAGE_CHARS) -> str:
    """A message as one line of at most ``n`` characters."""
    text = " ".join(str(message).split())
    return text if len(text) <= n else text[: n - 3] + "..."
