"""The paper's experiments: ``python -m tools.experiments composition|prediction``."""
