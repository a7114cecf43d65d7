"""garment_ops.sketch."""
