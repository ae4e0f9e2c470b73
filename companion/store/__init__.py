"""Durable per-drone storage (SQLite WAL flight history)."""
