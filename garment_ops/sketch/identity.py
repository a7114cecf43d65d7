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

While ``garment dataset resketch`` re-renders a type, its array holds sketches of two
framings; the group then records a *resketching* identity (:func:`resketching_identity`),
whose framing rule is ``"resketching"`` so that no reader, not even one that predates
this state, mistakes the mixed array for either framing::

    {"version": 2, "state": "resketching", "pass": 1,
     "framing": {"rule": "resketching", "size": 224},
     "from": <the identity before>, "to": <the identity being drawn>}

:func:`check_complete` (and so :func:`check_framing` and :func:`sketch_config_of`)
refuses it in one line that says how to finish.
"""

from __future__ import annotations

import json
from typing import Any, Mapping

from garment_ops.errors import GarmentError

from .config import SketchConfig

__all__ = ["LEGACY_IDENTITY", "RESKETCHING", "SKETCH_CODE_VERSION", "check_complete", "check_framing",
           "describe_framing", "framing_name", "framing_of", "identity_of_store", "identity_or_legacy",
           "is_resketching", "resketching_identity", "same_identity", "sketch_config_of", "sketch_identity"]

SKETCH_CODE_VERSION = 2
"""1: the fit framing only (stores before the body framing); 2: the body framing, and
augmentation with a hand's small shifts and scalings."""

LEGACY_IDENTITY: dict[str, Any] = {"version": 1, "framing": {"rule": "fit", "fill": 0.85}}
"""What sketches of a store or model with no recorded identity were drawn with."""


RESKETCHING = "resketching"
"""The framing rule (and state) of a type whose sketches are being re-rendered."""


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


def resketching_identity(old: Mapping[str, Any], new: Mapping[str, Any], pass_no: int) -> dict[str, Any]:
    """The identity of a type half re-rendered from ``old`` to ``new`` by resketch pass ``pass_no``."""
    size = new.get("framing", {}).get("size") or old.get("framing", {}).get("size")
    framing: dict[str, Any] = {"rule": RESKETCHING}
    if size:
        framing["size"] = int(size)
    return {"version": new.get("version", SKETCH_CODE_VERSION), "state": RESKETCHING, "pass": int(pass_no),
            "framing": framing, "from": dict(old), "to": dict(new)}


def is_resketching(identity: Mapping[str, Any] | None) -> bool:
    """True for the identity of a type whose sketches are being re-rendered."""
    return isinstance(identity, Mapping) and (
        identity.get("state") == RESKETCHING
        or (isinstance(identity.get("framing"), Mapping) and identity["framing"].get("rule") == RESKETCHING))


def check_complete(identity: Mapping[str, Any], store: str = "STORE", what: str = "the store's sketches") -> None:
    """Raise one clear :class:`GarmentError` when ``identity`` is a resketching one."""
    if is_resketching(identity):
        raise GarmentError(f"the store {store} is being resketched ({what} mix two framings): "
                           f"run garment dataset resketch {store} to finish")


def framing_name(identity: Mapping[str, Any]) -> str:
    """One word for ``garment dataset info``: "body", "fit" or "in progress"."""
    if is_resketching(identity):
        return "in progress"
    return str(identity.get("framing", {}).get("rule", "fit"))


def same_identity(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Two identities drawn by the same sketch code version with the same settings."""
    return (not is_resketching(a) and not is_resketching(b) and a.get("version") == b.get("version")
            and _same(a.get("framing", {}), b.get("framing", {})) and _plain(a.get("config")) == _plain(b.get("config")))


def _plain(value: Any) -> Any:
    """``value`` as a store's attributes hold it (JSON: tuples become lists)."""
    return json.loads(json.dumps(value))


def sketch_config_of(identity: Mapping[str, Any], size: int | None = None) -> SketchConfig:
    """The SketchConfig that draws (and normalises user sketches) like ``identity``
    (a resketching identity is refused: its array mixes two framings)."""
    check_complete(identity)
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
    if framing.get("rule") == RESKETCHING:
        return "mixed framings of an unfinished garment dataset resketch"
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

    sketches, model: identities (:func:`sketch_identity`, :func:`identity_of_store`);
    a resketching identity on either side is refused (:func:`check_complete`).
    """
    check_complete(sketches, what=what)
    check_complete(model, what="the model's sketches")
    a, b = sketches.get("framing", {}), model.get("framing", {})
    if not _same(a, b):
        raise GarmentError(
            f"{what} are drawn with the {describe_framing(a)}, but the model learned from the "
            f"{describe_framing(b)}; re-render them with 'garment dataset resketch STORE' or use a model "
            "trained on sketches of the same framing"
        )
