"""The files: ``schema`` (every dataset of every file, declared once), ``hdf5``
(writing and reading them, with dimension scales for xarray) and ``map_file``
(the map file, written in place: crash-safe and resumable). May import the parameters, axes and
conventions only.
"""
