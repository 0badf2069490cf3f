"""The analyses: what the engine's raw records mean.

``classify`` (codes, periods, TLE, the 0-1 test of ``zero_one``), ``runner``
(classified runs of many points, attractor following), ``orbits`` (Newton
shooting), ``continuation`` (pseudo-arclength), ``bifurcations`` and
``branching`` (located and named bifurcations). May import the engine,
``planning``, the files, mesh, parameters and conventions; never the jobs, the
explorer or the CLI.
"""
