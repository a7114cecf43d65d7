"""garment_ops: the pure library of the multimodal garment design system.

Subpackages: ``patterns`` (sewing patterns and their template meshes), ``body``
(the 10-d body shape space), ``drape`` (cloth simulation), ``sketch`` (line
drawings of drapes), ``dataset`` and ``learn``. Nothing here starts Ray or
talks to MLflow; importing a subpackage has no side effects.
"""

__version__ = "0.1.0"
