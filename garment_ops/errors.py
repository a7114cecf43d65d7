"""Errors that a user can cause and that the command line reports in one line."""


class GarmentError(ValueError):
    """Bad input from a user: the message says what is wrong and how to fix it."""


class ParameterError(GarmentError):
    """A parameter is unknown, missing, not finite or out of its range."""


class MeshError(GarmentError):
    """A mesh is broken: wrong shapes or indices, non-finite or out-of-bound
    coordinates, too large, or degenerate (the rule: :func:`garment_ops.io.check_mesh`)."""
