"""Benchmarks: rerunnable speed and convergence measurements (never asserted in tests)."""
