"""Benchmarks: each script prints JSON (run as ``python bench/<name>.py``)."""
