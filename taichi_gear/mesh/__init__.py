"""Mesh parameters from gear geometry (MODEL.md §4): NumPy, run once per gear pair.

The chain, one module a step:

* :mod:`.gear` — the gear-pair description (:class:`GearPair`), its units and validation,
  the TOML gear file and the paper's pair (MODEL.md Table 1 plus documented assumptions);
* :mod:`.geometry` — involute geometry: radii, path of contact, base pitch, contact ratio,
  where each tooth pair touches at a mesh phase;
* :mod:`.stiffness` — elastic tooth-pair stiffness by the potential-energy method
  (Hertzian, bending, shear, axial compressive, fillet-foundation);
* :mod:`.lubrication` — Hertz contact, EHL film thickness and oil-film stiffness, flash
  temperature and thermal deformation, the EHL friction coefficient;
* :mod:`.cycle` — all of it along one mesh cycle, load sharing, friction arms and
  factors, backlash, comprehensive stiffness, and the dimensionless tables the kernel reads;
* :mod:`.tables` — the mesh-phase tables (:class:`MeshTables`) and the zone-aligned step
  grid the kernel reads; :mod:`.presets` — the ``piecewise`` and ``paper`` tables that a
  ``ModelParams`` names; :mod:`.files` — gear and table files.

May import the files, the parameters and the conventions; never the engine, the analyses
or the jobs.
"""

from .cycle import MeshCycle, mesh_cycle, paper_tables
from .gear import GearError, GearPair, load_gear_file, paper_pair

__all__ = ["GearError", "GearPair", "MeshCycle", "load_gear_file", "mesh_cycle", "paper_pair",
           "paper_tables"]
