"""garment_ops.body."""
