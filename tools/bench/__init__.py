"""Benchmarks that print figures: ``python -m tools.bench composer|mock|companion|replay``."""
