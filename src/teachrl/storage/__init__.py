"""Storage: the only layer that touches files and databases."""
