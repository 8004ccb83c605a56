"""Benchmarks, run on demand; each prints one JSON line of figures."""
