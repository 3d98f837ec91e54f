"""Benchmarks: each module has ``run() -> None`` that prints numbers (never asserts)."""
