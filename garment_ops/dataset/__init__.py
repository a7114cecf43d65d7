"""garment_ops.dataset."""
