"""What a set of sketches was drawn with: the sketch identity.

A store records the identity of the code and settings that drew its sketches (each
garment type's group attribute ``sketches.identity``, written by ``garment dataset
build`` and ``garment dataset resketch``); a trained model records the identity of the sketches it learned
from. Sketches of one framing mean nothing to a model trained on another (a fit-framed
picture has no scale; a body-framed one does), so readers compare framings with
:func:`check_framing` and refuse a mismatch in one line.

Identity (plain JSON)::

    {"version": 2,                     # SKETCH_CODE_VERSION of the drawing code
     "framing": {"rule": "body", "window": [0.0, 0.8, 1.6], "size": 224},
     "config": {...}}                  # SketchConfig.to_dict() (absent for old stores)

Stores made before identities were recorded drew with the fit rule at ``fill`` 0.85:
:data:`LEGACY_IDENTITY`.
"""

from __future__ import annotations

from typing import Any, Mapping

from garment_ops.errors import GarmentError

from .config import SketchConfig

__all__ = ["LEGACY_IDENTITY", "SKETCH_CODE_VERSION", "check_framing", "describe_framing", "framing_of",
           "identity_of_store", "identity_or_legacy", "sketch_config_of", "sketch_identity"]

SKETCH_CODE_VERSION = 2
"""1: the fit framing only (stores before the body framing); 2: the body framing, and
augmentation with a hand's small shifts and scalings."""

LEGACY_IDENTITY: dict[str, Any] = {"version": 1, "framing": {"rule": "fit", "fill": 0.85}}
"""What sketches of a store or model with no recorded identity were drawn with."""


def framing_of(config: SketchConfig) -> dict[str, Any]:
    """The part of a sketch config that decides where a drawing lands on the image."""
    if config.framing == "body":
        return {"rule": "body", "window": [float(v) for v in config.window], "size": int(config.size)}
    return {"rule": "fit", "fill": float(config.fill), "size": int(config.size)}


def sketch_identity(config: SketchConfig) -> dict[str, Any]:
    """The identity of sketches drawn by this code with ``config`` (plain JSON)."""
    return {"version": SKETCH_CODE_VERSION, "framing": framing_of(config), "config": config.to_dict()}


def identity_of_store(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """The sketch identity a store's garment-type group records, :data:`LEGACY_IDENTITY` when none.

    attrs: the group's attributes; the identity is ``attrs["sketches"]["identity"]``
    (beside the array's count and size) and a model's is its metadata's ``"sketch"``.
    """
    info = attrs.get("sketches") if attrs else None
    ident = info.get("identity") if isinstance(info, Mapping) else None
    size = info.get("size") if isinstance(info, Mapping) else None
    return identity_or_legacy(ident, size)


def identity_or_legacy(ident: Mapping[str, Any] | None, size: int | None = None) -> dict[str, Any]:
    """``ident`` when it is an identity, else :data:`LEGACY_IDENTITY` (at ``size`` px)."""
    if isinstance(ident, Mapping) and isinstance(ident.get("framing"), Mapping):
        return dict(ident)
    legacy = {**LEGACY_IDENTITY, "framing": dict(LEGACY_IDENTITY["framing"])}
    if size:
        legacy["framing"]["size"] = int(size)
    return legacy


def sketch_config_of(identity: Mapping[str, Any], size: int | None = None) -> SketchConfig:
    """The SketchConfig that draws (and normalises user sketches) like ``identity``."""
    cfg = identity.get("config")
    if isinstance(cfg, Mapping):
        config = SketchConfig.from_dict(dict(cfg))
    else:
        fr = identity.get("framing", {})
        kw: dict[str, Any] = {"framing": fr.get("rule", "fit")}
        if "window" in fr:
            kw["window"] = tuple(fr["window"])
        if "fill" in fr:
            kw["fill"] = float(fr["fill"])
        config = SketchConfig(size=int(fr.get("size", size or 224)), **kw)
    if size is not None and config.size != size:
        from dataclasses import replace

        config = replace(config, size=int(size))
    return config


def describe_framing(framing: Mapping[str, Any]) -> str:
    """One phrase: 'body framing (window x 0 m, z 0.8 m, side 1.6 m)' or 'fit framing (scale-free)'."""
    if framing.get("rule") == "body":
        cx, cz, side = framing.get("window", (None, None, None))
        return f"body framing (window centred at x {cx:g} m, z {cz:g} m, {side:g} m a side)"
    return "fit framing (scale-free, drawn before the body framing)"


def _same(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    if a.get("rule") != b.get("rule"):
        return False
    if a.get("rule") == "body":
        return [round(float(v), 6) for v in a.get("window", [])] == [round(float(v), 6) for v in b.get("window", [])]
    return round(float(a.get("fill", 0.85)), 6) == round(float(b.get("fill", 0.85)), 6)


def check_framing(sketches: Mapping[str, Any], model: Mapping[str, Any], what: str = "these sketches") -> None:
    """Raise one clear :class:`GarmentError` when two identities' framings differ.

    sketches, model: identities (:func:`sketch_identity`, :func:`identity_of_store`).
    """
    a, b = sketches.get("framing", {}), model.get("framing", {})
    if not _same(a, b):
        raise GarmentError(
            f"{what} are drawn with the {describe_framing(a)}, but the model learned from the "
            f"{describe_framing(b)}; re-render them with 'garment dataset resketch STORE' or use a model "
            "trained on sketches of the same framing"
        )
