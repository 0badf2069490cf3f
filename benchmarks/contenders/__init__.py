"""Implementations of the engine's algorithm that the benchmark runs side by side.

Each module exposes ``run(points, grid, consts, transient, record, n_max, lyapunov)``; see
benchmarks/workload.py for the interface. They are not part of the package.
"""
