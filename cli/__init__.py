"""The ``taichi-gear`` command line (installed as the package ``taichi_gear_cli``)."""
