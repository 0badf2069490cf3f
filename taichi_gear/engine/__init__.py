"""The engine: parameters → step grid → kernel → raw per-point arrays.

``contract`` declares what the host gives the kernel and what it gets back; ``launch`` is
the host side (allocation, launches, ``RawRun``); the kernel's layers, from the bottom:
``lanes``, ``mesh_lookup``, ``model``, ``integrate``, ``record``, ``events``, ``kernel``.
The engine imports the parameters, tables and conventions below it, never the analyses,
jobs, files or plots above it (pyproject's import-linter contracts).
"""
