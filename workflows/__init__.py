"""Ray entrypoints (thin wrappers around garment_ops)."""
