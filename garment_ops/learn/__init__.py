"""garment_ops.learn."""
