"""Benchmarks (make bench): estimator, control cycle, whole stack, memory, messaging."""
