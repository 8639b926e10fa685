"""Offline studies: basin maps, sweeps, the report's figures and the benchmarks (no viewer)."""
