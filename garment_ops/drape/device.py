"""Which Warp device a drape runs on: ``cpu``, ``cuda`` or ``auto``.

A build config's ``device`` and ``garment drape --device`` name one of
:data:`DEVICES`; :func:`resolve_device` turns it into the device the simulation
runs on ("cpu" or "cuda"), which :attr:`DrapeSettings.device
<garment_ops.drape.settings.DrapeSettings.device>` carries into every Warp
array, model and launch of a drape. ``auto`` is CUDA when Warp finds a CUDA
device, else the CPU. Asking for CUDA where there is none is a
:class:`DeviceError` (one line), never a traceback from inside Warp.

:func:`check_device_name` is pure (no Warp import): configs validate with it.
"""

from __future__ import annotations

from garment_ops.errors import GarmentError

DEVICES = ("cpu", "cuda", "auto")
"""Names a user may give."""
RUN_DEVICES = ("cpu", "cuda")
"""Devices a drape runs on (``auto`` resolved)."""


class DeviceError(GarmentError):
    """An unknown device name, or CUDA asked for where there is none."""


def check_device_name(name, what: str = "device", allowed: tuple = DEVICES) -> str:
    """``name`` if it is one of ``allowed``, else a DeviceError naming ``what``."""
    if not isinstance(name, str) or name not in allowed:
        from garment_ops.limits import clip

        raise DeviceError(f"{what} must be one of {', '.join(allowed)}, got {clip(name)}")
    return name


NO_DRIVER_LINE = "Could not find or load the NVIDIA CUDA driver"
"""What Warp's native start-up prints on stderr on a machine without CUDA (our
own line says it instead)."""


def cuda_available() -> bool:
    """Whether Warp finds a CUDA device in this process (Warp initialised here;
    its native no-driver warning is dropped, anything else it prints is kept)."""
    import os
    import sys
    import tempfile

    import warp as wp

    from .settle import quiet_warp

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            quiet_warp()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            kept = [ln for ln in tmp.read().decode(errors="replace").splitlines(True) if NO_DRIVER_LINE not in ln]
            sys.stderr.write("".join(kept))
    return bool(wp.is_cuda_available())


def resolve_device(name: str, what: str = "device") -> str:
    """"cpu" or "cuda" for ``name`` in :data:`DEVICES` ("auto": CUDA when
    available); CUDA asked for where there is none is a one-line DeviceError."""
    check_device_name(name, what)
    if name == "cpu":
        return "cpu"
    has = cuda_available()
    if name == "auto":
        return "cuda" if has else "cpu"
    if not has:
        raise DeviceError(f"{what} cuda: Warp finds no CUDA device on this machine (no NVIDIA GPU or driver); "
                          "use cpu or auto")
    return "cuda"
