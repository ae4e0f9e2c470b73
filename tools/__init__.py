"""Experiments, builders and benchmarks: run as ``python -m tools.<name>``."""
