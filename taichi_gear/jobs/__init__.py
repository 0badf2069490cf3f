"""The jobs a user runs: ``trajectories``, ``sweep``, ``maps``, ``batch`` (with
``batch_spec`` and ``executors``) and ``benchmark``. May import the analyses and
everything below them; never the explorer or the CLI.
"""
