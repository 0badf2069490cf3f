"""Open any taichi_gear file by its ``kind`` attribute."""

from __future__ import annotations


def load(path):
    """TrajectoryResult, SweepResult, MapResult or MeshCycle, whichever ``path`` holds."""
    import h5py

    with h5py.File(path, "r") as f:
        kind = f.attrs.get("kind")
        stage = f.attrs.get("batch_stage")
    if stage is not None:
        raise ValueError(f"{path} is an unfinished batch file; complete it with "
                         "taichi-gear batch SPEC --resume")
    if isinstance(kind, bytes):
        kind = kind.decode()
    if kind == "trajectory":
        from .trajectories import TrajectoryResult

        return TrajectoryResult.load(path)
    if kind == "sweep":
        from .sweep import SweepResult

        return SweepResult.load(path)
    if kind == "map":
        from .behaviour_map import MapResult

        return MapResult.load(path)
    if kind == "tables":
        from .mesh.files import load_cycle

        return load_cycle(path)
    raise ValueError(f"not a taichi_gear file (kind={kind!r})")
