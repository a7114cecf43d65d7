"""garment_ops.patterns."""
