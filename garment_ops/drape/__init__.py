"""Draping sewing patterns on bodies with Newton's Style3D cloth solver (CPU).

    from garment_ops.drape import Draper
    draper = Draper()                      # one per process: kernels compile once
    result = draper.drape(sample, body)    # a DrapeResult: status, reason, verts, quality
"""

from .draper import Draper, DrapeSettings
from .result import REASONS, DrapeResult, Quality, Tolerances
from .stiffness import DENSITY, style3d_stiffness

__all__ = ["Draper", "DrapeSettings", "DrapeResult", "Quality", "Tolerances", "REASONS", "DENSITY", "style3d_stiffness"]
