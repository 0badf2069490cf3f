"""1-D sweeps: bifurcation diagrams in the five Poincaré sections with the TLE.

:func:`sweep` runs every parameter value as its own Taichi thread, following the attractor
along the sweep (``follow=True``, see :func:`taichi_gear.analysis.runner.run_followed`) or starting
every point from the same initial state. The :class:`SweepResult` knows its coordinate and
parameters, saves to HDF5 with the swept parameter as a dimension scale, and plots the
four-panel diagram of the paper's bifurcation figures.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from taichi_gear.analysis.bifurcations import Bifurcation
from taichi_gear.analysis.branching import bifurcation_table, sweep_branches
from taichi_gear.analysis.runner import (
    Classified,
    Progress,
    merge_classified,
    run_classified,
    run_followed,
    tile_size,
)
from taichi_gear.axes import Axis
from taichi_gear.conventions import AXIS_PARAMETERS, SECTIONS, STATUS_MEANINGS
from taichi_gear.engine.launch import point_array
from taichi_gear.files.hdf5 import (
    atomic_h5,
    check_outputs,
    model_and_numerics,
    open_results,
    parameter_attributes,
    write_attributes,
)
from taichi_gear.files.locks import writes
from taichi_gear.files.schema import (
    BRANCH_FIELDS,
    KIND_MEANINGS,
    N_MULTIPLIERS,
    SECTION_RECORD,
    SWEEP_FIELDS,
    dimension_scale,
    from_datasets,
    read_fields,
    to_datasets,
    write_fields,
)
from taichi_gear.params import ModelParams, Numerics, ParameterError, split_options
from taichi_gear.planning import check_resources, check_run, sweep_needs, with_integrator
from taichi_gear.point_fields import point_dataclass

from .options import BIFURCATION_TOL, DIRECTIONS, SWEEP, SWEEP_MAX_HITS

BIFURCATION_COLUMNS = ("param", "width", "kind", "label", "code_before", "code_after", "line",
                       "x", "branch", "smooth", "mu1", "mu2", "note")
#: What each column of the bifurcations group holds (its long_name; the model is
#: dimensionless): analysis.bifurcations.Bifurcation.
BIFURCATION_LONG_NAMES = {
    "param": "the swept parameter where it is located",
    "width": "the final bracket of its location (param ± width/2)",
    "kind": "mechanism (analysis.bifurcations.MECHANISMS)",
    "label": "A, B, ... in sweep order",
    "code_before": "the code before it, along its branch or the sweep",
    "code_after": "the code after it, along its branch or the sweep",
    "line": "the section line of a grazing, else ''",
    "x": "x at t = mT there (where it is drawn)",
    "branch": "the branch it was located on (-1: only simulation sees it)",
    "smooth": "1: the test function passed through zero; 0: the multipliers jumped "
              "(non-smooth)",
    "mu1_re": "real part of the first Floquet multiplier there",
    "mu1_im": "imaginary part of the first Floquet multiplier there",
    "mu2_re": "real part of the second Floquet multiplier there",
    "mu2_im": "imaginary part of the second Floquet multiplier there",
    "note": "what the codes do not say: a period-doubling's after-code that is not the "
            "doubled orbit's, and why (else '')",
}
#: Columns a bifurcations group of an earlier version lacks, with what they then mean.
BIFURCATION_DEFAULTS = {"branch": -1, "smooth": True, "mu1": complex(np.nan, np.nan),
                        "mu2": complex(np.nan, np.nan), "note": ""}


#: A sweep's classification: one array (N, …) per point field.
SweepPoints = point_dataclass("SweepPoints", "A sweep's classification, one array per field.")


@dataclass
class SweepResult(SweepPoints):
    """A 1-D sweep, indexed by the values of ``param`` in ascending-index order.

    Attributes:
        the point fields (point_fields.POINT_FIELDS: kind, n, pqrs, code, tle, status,
            floquet, zero_one), one array (N, …) each, inherited from SweepPoints.
        param: the swept parameter (omega, F or eps); values: its N values.
        params: the other model parameters (its ω, F or ε along the sweep is replaced by
            the values); numerics: the numerics; direction, follow, passes: how it ran.
        strobe: (N, M, 2) Poincaré points; final_state: (N, 2) end states.
        sections: per section p, q, r, s: ``v``, ``phase``, ``direction`` (N, H) padded
            with NaN / 0, ``count`` (N,) crossings recorded (both directions), and
            ``min_distance`` (N,) the grazing indicator (contract.RawRun.graze).
        steps_per_period: (N,) S of each point.
        orbit_code: (N,) the code of the stable periodic orbit Newton's method reaches
            from each point's final state ('' where none; taichi_gear.analysis.branching).
        branches: the continued branches, a row per branch point (schema.BRANCH_FIELDS:
            branch, value, n, x, v, stable, code, strobe_x, floquet; and ``ends``, why
            each branch stopped, by id), or None.
        bifurcations: the located bifurcations (taichi_gear.analysis.branching.bifurcation_table).
    """

    param: str
    values: np.ndarray
    params: ModelParams
    numerics: Numerics
    direction: str
    follow: bool
    passes: int
    strobe: np.ndarray
    final_state: np.ndarray
    sections: dict
    steps_per_period: np.ndarray
    bifurcations: list = field(default_factory=list)
    orbit_code: np.ndarray = None
    branches: dict | None = None
    arch: str = field(default="cpu")

    def summary(self) -> str:
        codes, counts = np.unique(self.code.astype(str), return_counts=True)
        order = np.argsort(-counts)[:4]
        common = ", ".join(f"{codes[i]} ×{counts[i]}" for i in order)
        passes = f"{self.passes} pass" + ("es" if self.passes != 1 else "")
        how = f"followed {self.direction} in {passes}" if self.follow else "no following"
        points = f"{self.values.size} point" + ("s" if self.values.size != 1 else "")
        return f"{self.param} sweep of {points}, {how} ({common})"

    def point(self, i: int) -> dict:
        return {"code": str(self.code[i]), "tle": float(self.tle[i]), "strobe": self.strobe[i]}

    # ------------------------------------------------------------------ I/O

    def save(self, path, extra_attrs: dict | None = None) -> None:
        """HDF5: coordinate ``<param>`` (dimension scale) and per-point datasets; with
        ``extra_attrs`` (e.g. a batch's provenance) added to the root attributes."""
        import h5py

        hits = self.sections["p"]["v"].shape[1]
        with atomic_h5(path) as f:
            attrs = parameter_attributes(self.params, self.numerics)
            attrs["max_hits"] = np.int32(hits)  # the H kept per line and point
            attrs[self.param] = np.nan  # swept: see the coordinate
            attrs.update(kind="sweep", param=self.param, direction=self.direction,
                         follow=np.int8(self.follow), passes=self.passes, arch=self.arch,
                         kind_meanings=KIND_MEANINGS,
                         status_meanings=" ".join(STATUS_MEANINGS))
            write_attributes(f, {**attrs, **(extra_attrs or {})})
            dimension_scale(f, self.param, self.values)
            dimension_scale(f, "period_index",
                            np.arange(1, self.strobe.shape[1] + 1, dtype=np.int32))
            dimension_scale(f, "hit", np.arange(hits, dtype=np.int32))
            dimension_scale(f, "multiplier", np.arange(1, N_MULTIPLIERS + 1, dtype=np.int8))
            write_fields(f, SWEEP_FIELDS, self._datasets(), {"point": self.param})
            g = f.create_group("bifurcations")
            g.attrs["long_name"] = ("bifurcations located on the test functions of the "
                                    "continued branches, and the changes only simulation "
                                    "sees (taichi_gear.analysis.branching)")
            for name in BIFURCATION_COLUMNS:
                column = [getattr(b, name) for b in self.bifurcations]
                if name in ("param", "width", "x"):
                    g[name] = np.array(column, dtype=np.float64)
                elif name in ("mu1", "mu2"):
                    g[f"{name}_re"] = np.array([c.real for c in column], dtype=np.float64)
                    g[f"{name}_im"] = np.array([c.imag for c in column], dtype=np.float64)
                elif name == "branch":
                    g[name] = np.array(column, dtype=np.int16)
                elif name == "smooth":
                    g[name] = np.array(column, dtype=np.int8)
                else:
                    g.create_dataset(name, data=np.array(column, dtype=object),
                                     dtype=h5py.string_dtype("utf-8"))
            index = dimension_scale(g, "bifurcation",
                                    np.arange(len(self.bifurcations), dtype=np.int32))
            for name in g:  # one dimension, named, for xarray (no phony dimensions)
                if name != "bifurcation":
                    g[name].dims[0].attach_scale(index)
                    g[name].attrs["long_name"] = BIFURCATION_LONG_NAMES[name]
                    if g[name].dtype.kind != "O":
                        g[name].attrs["units"] = "1"
            if self.branches is not None:
                self._save_branches(f)

    def _save_branches(self, f) -> None:
        """The ``branches`` group: its own dimension scales, so that
        xarray.open_dataset(path, group="branches") names its dimensions."""
        g = f.create_group("branches")
        g.attrs["long_name"] = ("periodic orbits continued along the sweep by "
                                "pseudo-arclength shooting (taichi_gear.analysis.continuation)")
        b = self.branches
        rows = b["value"].size
        dimension_scale(g, "branch_point", np.arange(rows, dtype=np.int32))
        dimension_scale(g, "orbit_point", np.arange(b["strobe_x"].shape[1], dtype=np.int32))
        dimension_scale(g, "multiplier", np.arange(1, N_MULTIPLIERS + 1, dtype=np.int8))
        data = {**{k: v for k, v in b.items() if k not in ("floquet", "ends")},
                "floquet/re": b["floquet"].real, "floquet/im": b["floquet"].imag}
        write_fields(g, BRANCH_FIELDS, data, {})
        g.attrs["ends"] = "; ".join(b.get("ends", []))  # why branch 0, 1, … stopped
        g.move("value", self.param)  # the parameter under its own name

    def _datasets(self) -> dict:
        """The per-point arrays by their names in the file (schema.SWEEP_FIELDS)."""
        data = {**to_datasets(self.point_fields()),
                "steps_per_period": self.steps_per_period,
                "x_end": self.final_state[:, 0], "v_end": self.final_state[:, 1],
                "poincare/x": self.strobe[:, :, 0], "poincare/v": self.strobe[:, :, 1],
                "orbit_code": (self.orbit_code if self.orbit_code is not None
                               else np.full(self.values.size, "", dtype=object))}
        for name in SECTIONS:
            for key, values in self.sections[name].items():
                data[f"sections/{name}/{key}"] = values
        return data

    @classmethod
    def load(cls, path) -> SweepResult:
        with open_results(path, "sweep") as (f, a):
            param = str(a["param"])
            values = f[param][()]
            a[param] = float(values[0])
            params, numerics = model_and_numerics(a)
            d = read_fields(f, SWEEP_FIELDS, {"point": values.size, "multiplier": N_MULTIPLIERS})
            found = _load_bifurcations(f["bifurcations"]) if "bifurcations" in f else []
            branches = _load_branches(f["branches"], param) if "branches" in f else None
        sections = {name: {key: d[f"sections/{name}/{key}"]
                           for key in (*SECTION_RECORD, "count", "min_distance")}
                    for name in SECTIONS}
        return cls(
            param=param, values=values, params=params, numerics=numerics,
            direction=str(a["direction"]), follow=bool(a["follow"]), passes=int(a["passes"]),
            **from_datasets(d), strobe=np.stack([d["poincare/x"], d["poincare/v"]], axis=2),
            final_state=np.stack([d["x_end"], d["v_end"]], axis=1),
            sections=sections, steps_per_period=d["steps_per_period"],
            bifurcations=found, orbit_code=d["orbit_code"], branches=branches,
            arch=str(a["arch"]),
        )

    def plot(self, path=None):
        """Four panels: Σ_n strobe x; Σ_p & Σ_q; Σ_r & Σ_s crossing velocities; the TLE."""
        from taichi_gear.plotting import plot_sweep

        return plot_sweep(self, path)


def _load_bifurcations(g) -> list[Bifurcation]:
    """The rows of a bifurcations group (the columns a file of an earlier version lacks
    take BIFURCATION_DEFAULTS)."""
    rows = g["param"].shape[0]
    columns = {}
    for name in BIFURCATION_COLUMNS:
        if name in ("mu1", "mu2"):
            if f"{name}_re" in g:
                columns[name] = [complex(a, b) for a, b in zip(g[f"{name}_re"][()],
                                                               g[f"{name}_im"][()])]
                continue
        elif name in g:
            values = g[name][()]
            columns[name] = [c.decode() if isinstance(c, bytes) else c.item()
                             if isinstance(c, np.generic) else c for c in values]
            if name == "smooth":
                columns[name] = [bool(c) for c in columns[name]]
            continue
        columns[name] = [BIFURCATION_DEFAULTS[name]] * rows
    return [Bifurcation(**dict(zip(columns, row))) for row in zip(*columns.values())]


def _load_branches(g, param: str) -> dict:
    rows = g[param].shape[0]
    sizes = {"branch_point": rows, "orbit_point": g["orbit_point"].shape[0],
             "multiplier": N_MULTIPLIERS}
    fields_ = tuple(fd for fd in BRANCH_FIELDS if fd.name != "value")
    d = read_fields(g, fields_, sizes)
    d["value"] = g[param][()]
    d["floquet"] = d.pop("floquet/re") + 1j * d.pop("floquet/im")
    ends = g.attrs.get("ends", "")
    ends = ends.decode() if isinstance(ends, bytes) else str(ends)
    d["ends"] = ends.split("; ") if ends else []
    return d


def branch_table(branches: list) -> dict:
    """The rows of the ``branches`` group from continued branches (continuation.Branch)."""
    longest = max((b.n for b in branches), default=1)
    rows = {"branch": [], "value": [], "n": [], "x": [], "v": [], "stable": [], "code": [],
            "strobe_x": [], "floquet": []}
    for k, b in enumerate(branches):
        size = b.values.size
        rows["branch"].append(np.full(size, k))
        rows["value"].append(b.values)
        rows["n"].append(np.full(size, b.n))
        rows["x"].append(b.z[:, 0])
        rows["v"].append(b.z[:, 1])
        rows["stable"].append(b.stable.astype(np.int8))
        rows["code"].append(b.code.astype(object))
        padded = np.full((size, longest), np.nan)
        padded[:, :b.n] = b.strobe[:, :, 0]
        rows["strobe_x"].append(padded)
        rows["floquet"].append(b.floquet)
    empty = {"strobe_x": np.zeros((0, longest)), "floquet": np.zeros((0, 2), complex),
             "code": np.zeros(0, dtype=object)}
    table = {k: (np.concatenate(v) if v else empty.get(k, np.zeros(0))) for k, v in rows.items()}
    table["ends"] = [b.end for b in branches]  # why each branch stopped, by id
    return table


def check_bifurcation_tol(axis: Axis, bifurcation_tol: float | None,
                          bifurcations: bool = True) -> float:
    """The width to which a sweep along ``axis`` locates its bifurcations (default
    BIFURCATION_TOL): narrower than the sweep's span, or a ParameterError."""
    tol = BIFURCATION_TOL if bifurcation_tol is None else bifurcation_tol
    span = abs(axis.stop - axis.start)
    if bifurcations and axis.num > 1 and tol >= span:
        raise ParameterError(f"bifurcation_tol must be smaller than the sweep's span "
                             f"|stop - start| = {span:g}, got {tol!r}")
    return tol


def check_sweep_job(follow: bool, fixed_transient: bool) -> None:
    """A fixed transient is the choice of a sweep whose points start afresh; a followed
    sweep would ignore it (it runs its points whole, in chunks): a ParameterError."""
    if fixed_transient and follow:
        raise ParameterError("fixed_transient (--fixed-transient) applies to a sweep whose "
                             "points start afresh (follow off: --no-follow); a followed "
                             "sweep runs every point's whole transient and record already")


def sweep_direction(axis: Axis, direction: str | None = None) -> str:
    """The direction in which a sweep from axis.start to axis.stop follows the attractor:
    ``direction`` if given and consistent with that order, else inferred from it."""
    inferred = "down" if axis.start > axis.stop else "up"
    if direction is None:
        return inferred
    if direction not in DIRECTIONS:
        raise ParameterError(f"direction must be up or down, got {direction!r}")
    if axis.start != axis.stop and direction != inferred:
        raise ParameterError(
            f"direction {direction!r} contradicts start {axis.start:g} "
            f"{'>' if inferred == 'down' else '<'} stop {axis.stop:g}: a sweep runs from "
            "start to stop (leave the direction out, or swap start and stop)")
    return direction


@SWEEP.takes
@writes("out")
def sweep(axis: Axis, *, fixed: dict | None = None, direction: str | None = None,
          follow: bool = True,
          numerics: Numerics | None = None, chunks: int | None = None,
          max_hits: int = SWEEP_MAX_HITS, arch: str | None = None,
          progress: Progress | None = None, out=None, plot=None,
          max_memory_gib: float | None = None, bifurcations: bool = True,
          bifurcation_tol: float | None = None, branch_progress: Progress | None = None,
          fixed_transient: bool = False, overwrite: bool = False,
          **model_options) -> SweepResult:
    """Sweep one parameter; every point is its own Taichi thread.

    The options of a sweep are declared in :data:`taichi_gear.jobs.options.SWEEP`,
    which checks them before any work.

    Args:
        axis: the swept parameter and its values, e.g. Axis("F", 0.2, 0.02, 400).
        fixed: values of the two other parameters of ω, F, ε (defaults ω = 1, F = 0.1,
            ε = 0.25).
        direction: ``up`` follows the attractor towards increasing values, ``down``
            towards decreasing ones (the paper sweeps F downwards); default: from start
            towards stop.
        follow: start each point from its predecessor's final state (sequential
            continuation, computed data-parallel); else every point from (x0, v0).
        numerics: numerical settings; chunks: parallel chunks when following.
        max_hits: crossings kept per section line and point.
        arch: the Taichi backend (runtime.use_arch); default: the process's choice.
        progress: called with (points done, points in all) as the sweep goes;
            branch_progress: with (stages done, stages) as the continuation goes
            (taichi_gear.analysis.branching.STAGES).
        out, plot: the HDF5 file and the figure to write at the end (checked first);
            ``out`` is refused if it holds another kind of our files, unless
            ``overwrite``, and while another run writes it (files.locks).
        max_memory_gib: the memory the sweep may use (default: half of what is available).
        bifurcations: continue the periodic orbits the sweep meets and locate their
            bifurcations on test functions, with the changes only simulation sees
            (taichi_gear.analysis.branching), to ``bifurcation_tol`` (default 1e-9 in the
            parameter).
        fixed_transient: with ``follow`` False, every point runs the whole transient and
            record (else in stages: analysis.stages.run_staged; a followed sweep runs its
            points in chunks, whole).
        **model_options: other ModelParams fields (zeta, Ds, Dd, model, preset, ...) or
            Numerics fields (transient, record, ...), as for :func:`trajectory`.
    """
    from taichi_gear.engine.runtime import use_arch

    # the declared options are checked by SWEEP.takes before this line; the library
    # follows in the direction given whatever the axis' order (the CLI and batch ask both
    # to agree: sweep_direction)
    if axis.name not in AXIS_PARAMETERS:
        raise ParameterError(f"a sweep runs along one of {', '.join(AXIS_PARAMETERS)}, got "
                             f"{axis.name!r} (a map over initial states is a basin: "
                             "taichi-gear map --x x0:… --y v0:…)")
    if direction is None:
        direction = sweep_direction(axis)
    check_sweep_job(follow, fixed_transient)
    check_outputs(out, plot, kind="sweep", overwrite=overwrite)
    tol = check_bifurcation_tol(axis, bifurcation_tol, bifurcations)
    model_options, numerics = split_options(model_options, numerics)
    params, fixed_vals = check_run((axis,), fixed or {}, numerics, **model_options)
    numerics = with_integrator(params, numerics)
    check_resources(f"a {axis.num}-point sweep", *sweep_needs(axis.num, numerics, max_hits),
                    out=out, max_memory_gib=max_memory_gib)
    if arch is not None:
        use_arch(arch)
    values = axis.values
    columns = {**{k: v for k, v in fixed_vals.items()}, axis.name: values}
    points = point_array(columns["omega"], columns["F"], columns["eps"], numerics.x0, numerics.v0)
    order = np.argsort(values, kind="stable")
    if direction == "down":
        order = order[::-1]
    if follow:
        classified, passes = run_followed(points[order], params, numerics, chunks=chunks,
                                     max_hits=max_hits, progress=progress)
        classified = merge_classified([(order, classified)], len(values))
    else:
        classified = _run_tiled(points, params, numerics, max_hits, progress, fixed_transient)
        passes = 1
    result = _result(axis, values, params, numerics, direction, follow, passes, classified)
    if bifurcations and values.size > 1:
        found = sweep_branches(values, classified, order, fixed_vals, axis.name, params,
                               numerics, bifurcation_tol=tol, progress=branch_progress)
        result.orbit_code = found.orbit_code
        result.branches = branch_table(found.branches)
        result.bifurcations = bifurcation_table(values, classified, order, fixed_vals,
                                                axis.name, params, numerics, found, tol)
    if out is not None:
        result.save(out)
    if plot is not None:
        result.plot(plot)
    return result


def _run_tiled(points, params, numerics, max_hits, progress, fixed_transient) -> Classified:
    """The points of a sweep that follows nothing, tile by tile: in stages
    (analysis.stages), or each the whole transient and record with ``fixed_transient``."""
    from taichi_gear.analysis.stages import run_staged

    n = points.shape[0]
    size = tile_size(numerics, float(points[:, 0].min()), max_hits)
    parts = []
    for start in range(0, n, size):
        idx = np.arange(start, min(start + size, n))
        if fixed_transient:
            part = run_classified(points[idx], params, numerics, max_hits=max_hits)
        else:
            part = run_staged(points[idx], params, numerics, max_hits=max_hits)
        parts.append((idx, part))
        if progress:
            progress(int(idx[-1]) + 1, n)
    return merge_classified(parts, n)


def _result(axis, values, params, numerics, direction, follow, passes,
            classified: Classified) -> SweepResult:
    from taichi_gear.engine.runtime import ensure_taichi

    raw, classes = classified.raw, classified.classification
    sections = {}
    for i, name in enumerate(SECTIONS):
        stored = np.minimum(raw.n_hits[:, i], raw.hit_v.shape[2])
        mask = np.arange(raw.hit_v.shape[2])[None, :] < stored[:, None]
        sections[name] = {
            "v": np.where(mask, raw.hit_v[:, i], np.nan),
            "phase": np.where(mask, raw.hit_phase[:, i], np.nan),
            "direction": np.where(mask, raw.hit_direction[:, i], 0).astype(np.int8),
            "count": raw.n_hits[:, i].copy(),
            "min_distance": raw.graze[:, i].copy(),
        }
    return SweepResult(
        param=axis.name, values=values, params=params, numerics=numerics, direction=direction,
        follow=follow, passes=passes, **classes.arrays(), strobe=raw.strobe,
        final_state=raw.final_state, sections=sections, steps_per_period=raw.steps_per_period,
        arch=ensure_taichi(),
    )

