"""Benchmarks: each module has ``run() -> None`` that prints numbers (never asserts).

Besides them, the closed-loop experiments they run: :mod:`~teachapp.bench.holding` (do the
guards hold?) and :mod:`~teachapp.bench.soak` (minutes of random hand guidance).
"""
