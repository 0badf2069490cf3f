"""2-D behaviour maps: a parameter plane coloured by the n-p-q-r-s code and the TLE.

:func:`behaviour_map` runs every (point, initial condition) as its own Taichi thread, in
tiles of whole rows whose size keeps memory bounded (see :func:`taichi_gear.analysis.runner.tile_size`).
Each finished tile is written into the output file and flushed, so an interrupted run
(Ctrl-C) leaves a readable file that holds every finished tile and says which are done.

File layout (netCDF-compatible HDF5, opens with ``xarray.open_dataset(path,
engine="h5netcdf")``): coordinates ``<y>`` and ``<x>`` (dimension scales named after the
parameters); 2-D ``n``, ``p``, ``q``, ``r``, ``s`` (int16), ``kind`` (int8, CF flags),
``code`` (int16 index into ``code_table``, CF flags), ``tle`` and ``zero_one`` (float64),
``status`` (int8,
CF flag masks), ``n_attractors`` (int8), ``x_end`` and ``v_end`` (float64: the end state
of the cell's attractor); with several initial conditions also
``ic_code`` (y, x, ic) and the ``ic_x0``/``ic_v0`` coordinates; ``tile_done`` (tile).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from taichi_gear.analysis.attractors import ATTRACTOR_TOL, distinct_attractors
from taichi_gear.analysis.basins import (
    Attractors,
    Basin,
    BasinCells,
    identify_attractors,
    parse_safe_states,
    visits_of,
)
from taichi_gear.analysis.runner import Classified, Progress, run_classified, tile_size
from taichi_gear.analysis.stages import StageProgress, StagesInterrupted, run_staged
from taichi_gear.axes import Axis, parse_axis
from taichi_gear.conventions import COUNTER_COLUMNS, STATE_AXES
from taichi_gear.engine.launch import RawRun, point_array
from taichi_gear.files.curve_table import CurveTable, curves_in
from taichi_gear.files.hdf5 import (
    check_outputs,
    model_and_numerics,
    open_results,
    parameter_attributes,
    resumable,
)
from taichi_gear.files.locks import writes
from taichi_gear.files.map_file import (
    CodeTable,
    MapFile,
    basin_in,
    code_table_in,
    stage_progress_in,
    write_map,
)
from taichi_gear.files.schema import (
    CELL_VALUES,
    MAP_CODE_FIELDS,
    MAP_FIELDS,
    MAP_VALUE_FIELDS,
    from_datasets,
    map_fields,
    map_sizes,
    read_fields,
    text_name,
    to_datasets,
)
from taichi_gear.params import (
    InitialConditions,
    ModelParams,
    Numerics,
    ParameterError,
    split_options,
)
from taichi_gear.planning import check_resources, check_run, map_needs, with_integrator
from taichi_gear.point_fields import point_dataclass

from .options import MAP

#: A map's cells: one array (ny, nx, …) per point field of each cell's representative
#: attractor, but the code, which a map holds as an index into its code table.
MapCells = point_dataclass("MapCells", "A map's cells: the point fields of each cell's "
                           "representative attractor, one array (ny, nx, …) each, and "
                           "the map-only values (files.schema.CELL_VALUES).",
                           exclude=("code",), extra=tuple((v.name, v.doc) for v in CELL_VALUES))
#: Default box of initial conditions for --ics: x0 and v0 in [-1.5, 1.5].


@dataclass
class MapResult(MapCells):
    """A behaviour map over axes (x, y); 2-D arrays have shape (y.num, x.num).

    Attributes:
        the point fields but the code (point_fields.POINT_FIELDS: kind, n, pqrs (…, 4),
            tle, status, floquet (…, 2) complex, zero_one), inherited from MapCells: of the
            most frequent attractor at each point over the initial conditions (ties go to
            the first initial condition); NaN or the field's fill where not computed.
        the map-only cell values (files.schema.CELL_VALUES: n_attractors, end_state,
            strobe_box, periods_run, settled, visits), inherited from MapCells.
        x, y: the axes; params: the model (its axis parameters set to the first values);
        numerics, ics: numerical settings and initial conditions.
        code_table: code strings; code_index: indices into it (-1 where not computed),
            the file's ``code`` dataset; codes() gives the strings.
        ic_code_index: (ny, nx, K) code index reached from each initial condition (the
            file's ``ic_code``).
        basin: on a map over (x0, v0), its attractors and their basins' measures
            (analysis.basins.Basin; None on other maps and unfinished ones).
        tile_done: (tiles,) 1 where a tile of rows is finished; complete: all done.
        fixed_transient: every cell ran the whole transient and record (the file's
            ``fixed_transient``); else in stages (analysis.stages).
        curves: the bifurcation curves of the plane, if the file holds them
            (``taichi-gear curves``; files.curve_table.CurveTable), else None.
    """

    x: Axis
    y: Axis
    params: ModelParams
    numerics: Numerics
    ics: InitialConditions
    code_table: list
    code_index: np.ndarray
    ic_code_index: np.ndarray
    tile_rows: int
    tile_done: np.ndarray
    complete: bool
    elapsed: float = 0.0
    arch: str = field(default="cpu")
    curves: CurveTable | None = None
    basin: Basin | None = None
    fixed_transient: bool = False

    @property
    def is_basin(self) -> bool:
        """Both axes are the initial state's (x0 and v0): a basin of attraction."""
        return is_basin(self.x, self.y)

    def codes(self) -> np.ndarray:
        """2-D array of code strings ('' where not computed)."""
        table = np.array(list(self.code_table) + [""], dtype=object)
        return table[self.code_index]

    def summary(self) -> str:
        done = int(self.tile_done.sum())
        codes, counts = np.unique(self.code_index[self.code_index >= 0], return_counts=True)
        order = np.argsort(-counts)[:4]
        common = ", ".join(f"{self.code_table[codes[i]]} ×{counts[i]}" for i in order)
        state = "" if self.complete else f" [incomplete: {done}/{self.tile_done.size} tiles]"
        multi = ""
        if self.ics.count > 1:
            multi = f", {int((self.n_attractors > 1).sum())} points with coexisting attractors"
        basin = "" if self.basin is None else f"; {self.basin.summary()}"
        return (f"{self.x.name} × {self.y.name} map of {self.x.num}×{self.y.num} points in "
                f"{self.elapsed:.1f} s ({common}{multi}){state}{basin}")

    def datasets(self) -> dict:
        """The map's arrays by the names of the map file's datasets (schema.MAP_FIELDS)."""
        return {**to_datasets(self.point_fields()), "code": self.code_index,
                "ic_code": self.ic_code_index,
                **{name: array for v in CELL_VALUES
                   for name, array in v.to_datasets(getattr(self, v.name)).items()}}

    def save(self, path) -> None:
        """Write this map's file (the layout ``taichi-gear map`` writes, by its writer; its
        curves, if any, are traced into a file by ``curves``), atomically."""
        plan = MapPlan(self.x, self.y, {}, self.params, self.numerics,
                       self.ics.states(self.numerics), self.tile_rows, self.arch,
                       fixed_transient=self.fixed_transient)
        write_map(path, self, map_attributes(plan, self.ics, arch=self.arch))

    def to_xarray(self):
        """The map as xarray opens its file (needs xarray and h5netcdf): the same variables,
        types, coordinates and attributes, since it is written by the map's own writer to a
        temporary file and read back whole; the ``floquet`` group's ``re`` and ``im``
        joined as ``floquet_re``, ``floquet_im``."""
        import os
        import tempfile

        import xarray as xr

        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "map.h5")
            self.save(path)
            with xr.open_dataset(path, engine="h5netcdf") as data, xr.open_dataset(
                    path, engine="h5netcdf", group="floquet") as floquet:
                return data.merge(floquet.rename(re="floquet_re", im="floquet_im")).load()

    @classmethod
    def load(cls, path) -> MapResult:
        """The map in the file at ``path``: finished, or being written (its tiles so far)."""
        with open_results(path, "map") as (f, a):
            legacy = a.get("batch_stage") is not None  # a batch's working file, earlier versions
            x, y = (parse_axis(str(a[f"{n}_spec"])) if legacy else
                    Axis(str(a[f"{n}_axis"]), *_axis_numbers(f, str(a[f"{n}_axis"])))
                    for n in "xy")
            a[x.name], a[y.name] = x.start, y.start
            params, numerics = model_and_numerics(a)
            ics = InitialConditions(int(a["ics"]), tuple(a["ics_box"]), bool(a["ics_random"]),
                                    int(a["ics_seed"]))
            if legacy:  # its codes as text
                table, data = _legacy_working_codes(f)
            else:
                table = code_table_in(f)
                data = read_fields(f, map_fields(int(a["ics"])),
                                   map_sizes(x.num, y.num, int(a["ics"])))
            complete = bool(a["complete"])
            elapsed = float(a["elapsed_s"])
            if not complete and "tile_seconds" in f:  # a run killed since its last stop
                elapsed = max(elapsed, float(f["tile_seconds"][()].sum()))
            return cls(
                x=x, y=y, params=params, numerics=numerics, ics=ics, code_table=table,
                **_cells(data), tile_rows=int(a["tile_rows"]), tile_done=f["tile_done"][()],
                complete=complete, elapsed=elapsed, arch=str(a["arch"]),
                curves=curves_in(f), basin=stored_basin(basin_in(f)),
                fixed_transient=bool(a.get("fixed_transient", 0)),
            )

    def plot(self, path=None):
        """Categorical code map and TLE map side by side (and attractor counts with --ics);
        a basin's first panel shows its attractors."""
        from taichi_gear.plotting import plot_map

        if self.basin is not None:
            from taichi_gear.map_plots import draw_basin

            return plot_map(self, path, first_panel=draw_basin)
        return plot_map(self, path)


def stored_basin(stored: dict | None) -> Basin | None:
    """The Basin of a map file's stored basin (files.map_file.basin_in)."""
    if stored is None:
        return None
    d, a = stored["attractors"], stored["measures"]
    count = d["kind"].size
    attractors = Attractors(
        kind=d["kind"], n=d["n"], code=d["code"], confirmed=d["confirmed"].astype(bool),
        strobe=np.stack([d["strobe_x"], d["strobe_v"]], axis=-1),
        box=np.full((count, 4), np.nan),
        floquet=d["floquet/re"] + 1j * d["floquet/im"],
        tle=d["tle"], pqrs=np.full((count, 4), np.nan), visits=d["visits"],
        cells=d["cells"], fraction=d["fraction"], fraction_error=d["fraction_error"],
        safe=d["safe"].astype(bool))
    return Basin(label=stored["label"], attractors=attractors,
                 unidentified=float(a["unidentified_fraction"]),
                 entropy=float(a["basin_entropy"]),
                 boundary_entropy=float(a["boundary_basin_entropy"]),
                 boundary_boxes=int(a["boundary_boxes"]), entropy_box=int(a["entropy_box"]),
                 safe_states=tuple(str(a["safe_states"]).split(",")),
                 safe_fraction=float(a["safe_fraction"]))


def _cells(data: dict) -> dict:
    """MapResult's per-cell attributes from the map file's datasets (by their names)."""
    code = data["code"]
    return {**from_datasets(data, exclude=("code",)), "code_index": code,
            "ic_code_index": data["ic_code"] if "ic_code" in data else code[..., None],
            **{v.name: v.from_datasets(data) for v in CELL_VALUES}}


def _legacy_working_codes(f) -> tuple[list, dict]:
    """(code table, datasets) of a batch's working map file of an earlier version, whose
    codes were text until the batch finished it: the unfinished tiles have empty codes."""
    ny, nx = f["kind"].shape  # the sizes of the datasets an earlier version lacked
    data = read_fields(f, MAP_VALUE_FIELDS, map_sizes(nx, ny, 1))
    texts = {name: np.char.decode(f[text_name(name)][()], "utf-8")
             for name in MAP_CODE_FIELDS}
    table = sorted(set(np.unique(np.concatenate([t.ravel() for t in texts.values()]))) - {""})
    index = {c: i for i, c in enumerate(table)}
    for name, text in texts.items():
        data[name] = np.vectorize(lambda c: index.get(c, -1), otypes=[np.int16])(text)
    if data["ic_code"].shape[-1] == 1:
        del data["ic_code"]
    return table, data


def _axis_numbers(f, name):
    values = f[name][()]
    return float(values[0]), float(values[-1]), int(values.size)


# ---------------------------------------------------------------------- computing


@dataclass(frozen=True)
class MapPlan:
    """Everything a tile of a map needs (picklable, so that another process can run it).

    Attributes:
        x, y: the axes; fixed: the third parameter's value; base: the model parameters
            (axis parameters at their first values); numerics: numerical settings;
        states: (K, 2) initial conditions; rows: rows of the map per tile; arch: the
            backend that runs the tiles (runtime.use_arch; None: the process's choice);
        safe: the meshing states called safe in a basin's measures;
        fixed_transient: every point runs the whole transient and record (else in stages:
            analysis.stages).
    """

    x: Axis
    y: Axis
    fixed: dict
    base: ModelParams
    numerics: Numerics
    states: np.ndarray
    rows: int
    arch: str | None = None
    safe: tuple = ("drive",)
    fixed_transient: bool = False

    @property
    def tiles(self) -> int:
        return int(np.ceil(self.y.num / self.rows))

    @property
    def points(self) -> int:
        """(point, initial condition) threads of the whole map."""
        return self.x.num * self.y.num * self.states.shape[0]

    def rows_of(self, tile: int) -> slice:
        return slice(tile * self.rows, min((tile + 1) * self.rows, self.y.num))


def plan_map(x: Axis, y: Axis, *, fixed: dict | None = None, numerics: Numerics | None = None,
             ics: InitialConditions | None = None, tile_points: int | None = None,
             arch: str | None = None, safe: str = "drive", fixed_transient: bool = False,
             **model_options) -> MapPlan:
    """Validate a map and cut it into tiles of whole rows (``tile_points`` threads each, or
    the default of :func:`taichi_gear.analysis.runner.tile_size`). Starts nothing."""
    from taichi_gear.engine.runtime import use_arch

    model_options, numerics = split_options(model_options, numerics)
    ics = ics or InitialConditions()
    base, fixed_vals = check_run((x, y), fixed or {}, numerics, **model_options)
    numerics = with_integrator(base, numerics)
    tile_points = MAP["tile_points"].check(tile_points)
    if arch is not None:
        use_arch(arch)
    on_states = [a.name for a in (x, y) if a.name in STATE_AXES]
    if on_states and ics.count > 1:
        raise ParameterError(f"a map over the initial state ({', '.join(on_states)}) starts "
                             f"each cell from its own state: --ics must be 1, got {ics.count}")
    safe_states = parse_safe_states(safe)
    states = ics.states(numerics)
    k = states.shape[0]
    if tile_points is None:
        tile_points = tile_size(numerics, omega_floor(x, y, fixed_vals), 0)
    rows = max(1, tile_points // (x.num * k))
    return MapPlan(x, y, fixed_vals, base, numerics, states, rows, arch, safe_states,
                   bool(fixed_transient))

    
def is_basin(x: Axis, y: Axis) -> bool:
    """Both axes are the initial state's: the map is a basin of attraction."""
    return {x.name, y.name} == set(STATE_AXES)


def map_basin(result: MapResult, safe_states: tuple) -> Basin:
    """The attractors of a finished basin map and their basins' measures
    (analysis.basins.identify_attractors)."""
    p = result.params
    cells = BasinCells(result.kind, result.n, result.codes(), result.pqrs, result.visits,
                       result.end_state, result.strobe_box, result.tle)
    return identify_attractors(cells, (p.omega, p.F, p.eps), p, result.numerics,
                               safe_states=safe_states)


def omega_floor(x: Axis, y: Axis, fixed: dict) -> float:
    """The smallest ω of the plane (it needs the most steps per period)."""
    for axis in (x, y):
        if axis.name == "omega":
            return min(axis.start, axis.stop)
    return fixed["omega"]


@MAP.takes
@writes("out")
def behaviour_map(x: Axis, y: Axis, *, fixed: dict | None = None,
                  numerics: Numerics | None = None, ics: InitialConditions | None = None,
                  out=None, tile_points: int | None = None, arch: str | None = None,
                  progress: Progress | None = None, plot=None,
                  max_memory_gib: float | None = None, safe: str = "drive",
                  fixed_transient: bool = False, resume: bool = False,
                  overwrite: bool = False, announce=None, finishing=None,
                  **model_options) -> MapResult:
    """Classify every point of the (x, y) parameter plane.

    Args:
        x, y: the axes, two different ones of ω, F, ε.
        fixed: the value of the third parameter (default ω = 1, F = 0.1, ε = 0.25).
        numerics: numerical settings (``numerics.lyapunov`` switches the TLE).
        ics: initial conditions per point (default: just numerics.x0, v0).
        out: HDF5 path, each finished tile written and flushed; refused while another run
            writes it (files.locks), or if it is another kind of file, unless ``overwrite``.
        tile_points: (point, initial condition) threads per tile; default from memory and
            the backend (:func:`taichi_gear.analysis.runner.tile_size`). Tiles hold whole rows.
        progress: called with (points done, points in all) after every tile; plot: the
            figure to draw at the end (its format checked before any work).
        max_memory_gib: the memory the map may use (default: half of what is available);
            a larger map is refused before any work (planning.check_resources).
        safe: on a basin (axes x0, v0), the meshing states called safe (analysis.basins.
            parse_safe_states); its attractors are identified after the last tile.
        fixed_transient: every point runs the whole transient and record, as before stages
            (bit for bit); else one settled on a confirmed orbit stops early (run_staged).
        resume: go on with the interrupted map at ``out`` of this run (axes, parameters,
            numerics, version): its finished tiles and stages are kept, the result that of
            an uninterrupted run bit for bit (a run killed by SIGKILL included: the file is
            written in place, files.map_file.MapFile); without a file at ``out``, a new map.
        announce: called with the MapPlan once every check passed (jobs.duration).
        finishing: called with the complete MapResult before its file at ``out`` is
            finished; returns what else goes into the final file (functions of the open
            file: the curves, jobs.map_curves.traced_curves). Should it fail or be
            interrupted, the file keeps every tile, not complete: --resume finishes it.
        **model_options: other ModelParams fields, or Numerics fields (transient, record,
            ...), as for :func:`taichi_gear.jobs.trajectories.trajectory`.

    On KeyboardInterrupt the finished tiles, and the finished stages of the tile under way,
    are kept (``complete`` False), and the interrupt is raised again once the file is shut.
    """
    ics = ics or InitialConditions()
    check_outputs(out, plot, kind="map", overwrite=overwrite)
    plan = plan_map(x, y, fixed=fixed, numerics=numerics, ics=ics, tile_points=tile_points,
                    arch=arch, safe=safe, fixed_transient=fixed_transient, **model_options)
    check_resources(f"a {x.num}×{y.num} map", *map_needs(x.num * y.num, plan.states.shape[0], plan.numerics),
                    out=out, max_memory_gib=max_memory_gib)
    if announce is not None:  # every check passed: e.g. how long it will take
        announce(plan)
    run = _resumed_map(plan, ics, out) if resume else None
    if run is None:
        run = _MapRun(plan, empty_result(plan, ics))
        if out is not None:
            run.file = MapFile.create(out, x, y, map_attributes(plan, ics), plan.states,
                                      plan.tiles)
            run.file.codes = CodeTable(run.result.code_table)
    run.compute(progress)
    result, file = run.result, run.file
    if file is not None:  # every tile is in the file: what fails now loses none of them
        groups = finishing(result) if finishing is not None else ()
        renumber_codes(result, file.finish(result.elapsed, result.basin, groups=groups))
    from taichi_gear.engine.runtime import ensure_taichi

    result.arch = ensure_taichi()
    if plot is not None:
        result.plot(plot)
    return result


@dataclass
class _MapRun:
    """A map under way: its plan, result and file, the seconds spent before (a resumed
    run) and the stage progress of an interrupted tile."""

    plan: MapPlan
    result: MapResult
    file: MapFile | None = None
    elapsed: float = 0.0
    stage_progress: dict = field(default_factory=dict)

    def compute(self, progress: Progress | None) -> None:
        """The tiles not done, each written into the file as it finishes, then a basin's
        attractors. On KeyboardInterrupt the file keeps the finished tiles and the stages
        of the tile under way; on any other failure a new map's file is deleted."""
        plan, result, file = self.plan, self.result, self.file
        codes = file.codes if file is not None else CodeTable(result.code_table)
        x, y = plan.x, plan.y
        started = time.monotonic() - self.elapsed
        try:
            for t in np.nonzero(result.tile_done == 0)[0]:
                tile_started = time.monotonic()
                data = codes.encode(compute_tile(plan, t, self.stage_progress.pop(t, None)))
                store_tile(result, plan.rows_of(t), data)
                if file is not None:
                    file.write_tile(int(t), data, time.monotonic() - tile_started)
                result.tile_done[t] = 1
                if progress:
                    progress(min(int(result.tile_done.sum()) * plan.rows, y.num) * x.num,
                             y.num * x.num)
            if is_basin(x, y):  # its attractors, before the file says it is complete
                result.basin = map_basin(result, plan.safe)
            result.complete = True
        except KeyboardInterrupt as stop:
            result.elapsed = time.monotonic() - started
            if file is not None:
                if isinstance(stop, StagesInterrupted) and stop.progress is not None:
                    file.interrupted(result.elapsed, int(t), stop.progress.arrays())
                else:
                    file.interrupted(result.elapsed)
            raise
        except BaseException:
            if file is not None:
                file.abandon()
            raise
        result.elapsed = time.monotonic() - started


def _resumed_map(plan: MapPlan, ics: InitialConditions, out) -> _MapRun | None:
    """The interrupted map at ``out`` of this run, to go on with (None: no file there).
    Its tiles are cut as that run cut them (the default tile size depends on the memory
    free when a map starts)."""
    import dataclasses

    run = resumed_map_file(out, plan, map_attributes(plan, ics))
    if run is None:
        return None
    file, result, stage_progress = run
    return _MapRun(dataclasses.replace(plan, rows=result.tile_rows), result, file,
                   result.elapsed, stage_progress)


def resumed_map_file(out, plan: MapPlan, attrs: dict, check: bool = True):
    """(MapFile, MapResult, {tile: StageProgress}) of the interrupted map file at ``out``
    to go on with, the path ``map --resume`` and ``batch --resume`` share; None where there
    is no file. With ``check``, it must be of a run of root attributes ``attrs`` (all but
    its tile rows, which the file keeps: files.hdf5.resumable)."""
    import h5py

    path = resumable(out, "map", attrs, ignore=("tile_rows",)) if check else out
    if path is None:
        return None
    result = MapResult.load(path)
    tiles = -(-plan.y.num // max(1, result.tile_rows))
    if result.tile_done.size != tiles:
        raise ParameterError(f"{path} has {result.tile_done.size} tiles, this run "
                             f"{tiles}: not resumed")
    with h5py.File(path, "r") as f:
        stored = stored_stage_progress(f)
    stage_progress = {}
    if stored is not None and not result.tile_done[stored[0]]:
        stage_progress[stored[0]] = stored[1]
    return MapFile.reopen(path, CodeTable(result.code_table)), result, stage_progress


def empty_result(plan: MapPlan, ics: InitialConditions) -> MapResult:
    """A MapResult with nothing computed yet (the fill values of the map file)."""
    x, y, k = plan.x, plan.y, plan.states.shape[0]
    empty = {f.name: f.empty(map_sizes(x.num, y.num, k)) for f in MAP_FIELDS}
    return MapResult(
        x=x, y=y, params=plan.base, numerics=plan.numerics, ics=ics, code_table=[],
        **_cells(empty), tile_rows=plan.rows, tile_done=np.zeros(plan.tiles, np.int8),
        complete=False, fixed_transient=plan.fixed_transient,
    )


def map_attributes(plan: MapPlan, ics: InitialConditions, arch: str | None = None) -> dict:
    """Root attributes of a map file (see the module docstring); ``arch``: the backend
    that ran it (default: the one the plan's map is about to start)."""
    from taichi_gear.engine.runtime import ensure_taichi

    x, y = plan.x, plan.y
    attrs = parameter_attributes(plan.base, plan.numerics)
    attrs.update(kind="map", x_axis=x.name, y_axis=y.name, x_spec=x.spec(), y_spec=y.spec(),
                 ics=plan.states.shape[0], ics_box=np.array(ics.box, float),
                 ics_random=np.int8(ics.random), ics_seed=ics.seed, tile_rows=plan.rows,
                 fixed_transient=np.int8(plan.fixed_transient),
                 complete=np.int8(0), elapsed_s=0.0,
                 arch=arch or ensure_taichi(plan.arch))  # about to run: start it
    attrs[x.name] = np.nan
    attrs[y.name] = np.nan
    return attrs


def stored_stage_progress(f) -> tuple[int, StageProgress] | None:
    """(tile, StageProgress) of the tile an interrupted map left in the open file ``f``
    (a map file, or a batch's side file); None where there is none."""
    stored = stage_progress_in(f)
    return None if stored is None else (stored[0], StageProgress.from_arrays(stored[1]))


def compute_tile(plan: MapPlan, tile: int, resume_from: StageProgress | None = None) -> dict:
    """Integrate and classify the rows of one tile for every initial condition (going on
    from ``resume_from``, the tile's progress through its stages when it was interrupted).

    A pure function of (plan, tile): any process can run it. Returns (rows, x) arrays
    ``n``, ``kind``, ``tle``, ``status``, ``n_attractors``, ``p`` … ``s`` of the point's
    most frequent attractor, ``code_text`` (its code string) and ``ic_code_text`` (rows,
    x, K): the code reached from each initial condition."""
    from taichi_gear.engine.runtime import use_arch

    x, y = plan.x, plan.y
    rows = plan.rows_of(tile)
    yv = y.values[rows]
    grid = {x.name: np.broadcast_to(x.values[None, :], (yv.size, x.num)),
            y.name: np.broadcast_to(yv[:, None], (yv.size, x.num))}
    for name, value in plan.fixed.items():
        grid[name] = np.full((yv.size, x.num), value)
    states = plan.states
    k = states.shape[0]
    cols = [np.repeat(grid[name].ravel(), k) for name in ("omega", "F", "eps")]
    x0, v0 = (np.repeat(grid[name].ravel(), k) if name in grid else
              np.tile(states[:, c], yv.size * x.num) for c, name in enumerate(STATE_AXES))
    points = point_array(*cols, x0, v0)
    if plan.arch is not None:  # a worker process runs on the plan's backend
        use_arch(plan.arch)
    run = cell_outcomes(points, k, plan.base, plan.numerics, plan.fixed_transient,
                        resume_from)
    classes, pick = run.classified.classification, run.pick
    shape = (yv.size, x.num)
    # of each point: its representative outcome, and the number of attractors
    values = {**to_datasets({name: array[pick] for name, array in classes.arrays().items()
                             if name != "code"}),
              **{name: array for v in CELL_VALUES
                 for name, array in v.to_datasets(CELL_VALUE_OF[v.name](run)).items()}}
    data = {f.name: f.cast(values[f.name].reshape(shape + values[f.name].shape[1:]))
            for f in MAP_VALUE_FIELDS}
    data[text_name("code")] = np.asarray(classes.code, dtype=object)[pick].reshape(shape)
    data[text_name("ic_code")] = np.asarray(classes.code, dtype=object).reshape(shape + (k,))
    return data


class TileRun(NamedTuple):
    """The outcomes of some cells, K initial states each (:func:`cell_outcomes`): their
    records and classification (all initial states, cell-major), each cell's attractor
    labels (C, K: 0 the most reached) and the row of its representative outcome (the first
    that reached attractor 0), the cells' attractor counts, each point's periods run and
    whether it settled, and the numerics. What a tile's cell values are computed from."""

    classified: Classified
    labels: np.ndarray
    pick: np.ndarray
    n_attractors: np.ndarray
    periods_run: np.ndarray
    settled: np.ndarray
    numerics: Numerics

    @property
    def raw(self) -> RawRun:
        return self.classified.raw


def cell_outcomes(points: np.ndarray, k: int, base: ModelParams, numerics: Numerics,
                  fixed_transient: bool, resume_from: StageProgress | None = None) -> TileRun:
    """The map's rule for cells of K initial states each (points: rows ω, F, ε, x0, v0,
    K consecutive rows a cell), shared by a map's tiles and the explorer's attractors of a
    cell: each state run in stages (analysis.stages; going on from ``resume_from``), or the
    whole transient and record with ``fixed_transient``, as the map file records; its
    outcomes grouped into attractors (analysis.attractors.distinct_attractors)."""
    if fixed_transient:
        classified = run_classified(points, base, numerics, max_hits=0)
        periods_run = np.full(points.shape[0], numerics.transient + numerics.record)
        settled = np.zeros(points.shape[0], bool)
    else:
        classified = run_staged(points, base, numerics, resume_from=resume_from)
        periods_run, settled = classified.periods_run, classified.settled
    classes, raw = classified.classification, classified.raw
    cells = points.shape[0] // k
    labels = np.zeros((cells, k), np.int64)
    pick = np.arange(cells) * k  # the representative outcome of each cell
    n_attr = np.ones(cells, dtype=np.int8)
    if k > 1:
        for i in range(cells):
            sl = slice(i * k, (i + 1) * k)
            labels[i] = distinct_attractors(classes.kind[sl], classes.code[sl], raw.strobe[sl],
                                            np.maximum(classes.n[sl], 1),
                                            ATTRACTOR_TOL * numerics.period_tol)
            n_attr[i] = labels[i].max() + 1
            pick[i] = i * k + int(np.argmax(labels[i] == 0))
    return TileRun(classified, labels, pick, n_attr, periods_run, settled, numerics)


#: How a tile computes each map-only cell value (files.schema.CELL_VALUES), one array per
#: cell (its first axis), from the TileRun.
CELL_VALUE_OF = {
    "n_attractors": lambda run: run.n_attractors,
    "end_state": lambda run: run.raw.final_state[run.pick],
    "strobe_box": lambda run: strobe_box(run.raw.strobe[run.pick]),
    "periods_run": lambda run: run.periods_run[run.pick],
    "settled": lambda run: run.settled[run.pick],
    "visits": lambda run: visits_of(run.raw.counts[run.pick,
                                                   COUNTER_COLUMNS[run.numerics.counting]]),
}


def strobe_box(strobe: np.ndarray) -> np.ndarray:
    """(P, 4) x_min, x_max, v_min, v_max of each point's recorded strobe points (P, M, 2);
    NaN where none is finite."""
    finite = np.all(np.isfinite(strobe), axis=2)
    box = np.empty((strobe.shape[0], 4))
    for c in (0, 1):  # one contiguous (P, M) plane a coordinate; fmin and fmax skip NaN
        plane = np.where(finite, strobe[:, :, c], np.nan)
        box[:, 2 * c] = np.fmin.reduce(plane, axis=1)
        box[:, 2 * c + 1] = np.fmax.reduce(plane, axis=1)
    return box


def renumber_codes(result: MapResult, new_of_old: np.ndarray) -> None:
    """The result's codes numbered as its finished file numbers them (MapFile.finish:
    the order they first appear tile by tile, which is the order a map met them when its
    tiles ran in order, as here: then nothing changes)."""
    if np.array_equal(new_of_old, np.arange(new_of_old.size)):
        return
    lookup = np.concatenate([new_of_old, [-1]]).astype(np.int16)  # -1 stays -1
    result.code_index = lookup[result.code_index]
    result.ic_code_index = lookup[result.ic_code_index]
    result.code_table[:] = [result.code_table[i] for i in np.argsort(new_of_old)]


def store_tile(result: MapResult, rows: slice, data: dict) -> None:
    """Copy an encoded tile (datasets by name) into the result arrays."""
    for name, values in _cells(data).items():
        getattr(result, name)[rows] = values
