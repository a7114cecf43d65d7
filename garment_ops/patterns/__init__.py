"""Parametric sewing patterns for shirt, skirt and kimono.

``make_sample(type, params, measurements, material, resolution)`` builds a
pattern on a body and meshes it in the type's fixed template topology;
``GARMENTS`` is the registry of types. See :mod:`.core` for the vocabulary and
the frame convention, :mod:`.template` for the topology.
"""

from .core import Edge, Interface, Panel, Pattern, Stitch
from .material import Material
from .migrate import PARAMS_VERSION, migrate_params
from .params import ParamSpec, describe, from_dict, normalise, denormalise, specs, to_vector, validate
from .sample import (
    GARMENTS,
    GarmentType,
    PanelInfo,
    PatternSample,
    StitchChains,
    coerce_material,
    coerce_params,
    garment,
    make_sample,
    random_sample,
    reference_measurements,
    sample_params,
    template,
)
from .sizing import MIN_EASE

__all__ = [
    "Edge", "Interface", "Panel", "Pattern", "Stitch", "Material", "ParamSpec", "describe", "from_dict",
    "normalise", "denormalise", "specs", "to_vector", "validate", "GARMENTS", "GarmentType", "PanelInfo",
    "PatternSample", "StitchChains", "coerce_material", "coerce_params", "garment", "make_sample",
    "random_sample", "reference_measurements", "sample_params", "template", "MIN_EASE", "PARAMS_VERSION",
    "migrate_params",
]
