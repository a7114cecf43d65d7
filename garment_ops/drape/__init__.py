"""garment_ops.drape."""
