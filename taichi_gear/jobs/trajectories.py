"""Single-trajectory inspection: :func:`trajectory` and its :class:`TrajectoryResult`.

The result knows its parameters and numerics, the code and top Lyapunov exponent, the
stroboscopic points of the recorded window, every recorded section crossing and the
history of the last few mesh periods; it saves to the HDF5 layout documented in docs/FILES.md
(``save``/``load``) and draws the phase portrait with the meshing-force history (``plot``).

:func:`run_orbit`, the other job of one parameter point, is the Newton shooting of
:func:`taichi_gear.analysis.orbits.run_orbit` with the options declared in
:data:`taichi_gear.jobs.options.ORBIT`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from taichi_gear.analysis import orbits
from taichi_gear.analysis.classify import classify_run, multipliers_text
from taichi_gear.conventions import (
    KIND_NAMES,
    LEGACY_KIND_NAMES,
    SECTION_LINES,
    SECTIONS,
    STATE_NAMES,
    STATUS_MEANINGS,
    section_levels,
)
from taichi_gear.engine.launch import Window, join_records, point_array, run_points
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
    ADDED_LATER,
    N_MULTIPLIERS,
    TRAJECTORY_FIELDS,
    dimension_scale,
    from_datasets,
    point_field_datasets,
    read_fields,
    to_datasets,
    write_fields,
)
from taichi_gear.params import ModelParams, Numerics, ParameterError, split_options
from taichi_gear.planning import bytes_per_point, check_point, check_resources, with_integrator
from taichi_gear.point_fields import point_dataclass, point_field
from taichi_gear.progress import Progress
from taichi_gear.wording import tle_text

from .options import ORBIT

#: RK4 steps of one launch of a long trajectory's transient: about a second on one core.
CHUNK_STEPS = 3e7


def kind_index(name: str) -> int:
    """The kind of a classification name, those of earlier versions included."""
    if name in LEGACY_KIND_NAMES:
        return LEGACY_KIND_NAMES[name]
    if name not in KIND_NAMES:
        raise ValueError(f"unknown classification {name!r}")
    return KIND_NAMES.index(name)



#: One point's classification as plain values (point_fields.POINT_FIELDS).
TrajectoryPoint = point_dataclass("TrajectoryPoint", "A trajectory's classification.")
#: The root attributes the trajectory file keeps its point fields in, where the name
#: differs (the root's ``kind`` is the file's kind; the point's is ``classification``,
#: by its name).
ATTRIBUTE_NAMES = {"kind": "classification"}


#: What the trajectory file's sections and history datasets hold (their long_names; the
#: model is dimensionless, time t = omega_n tau).
SECTION_LONG_NAMES = {"t": "time", "v": "velocity", "phase": "mesh phase t/T mod 1",
                      "direction": "direction (+1 upwards, -1 downwards)"}
HISTORY_LONG_NAMES = {"t": "time t of the sample", "x": "displacement x (dynamic "
                      "transmission error)", "v": "velocity x'", "Fm": "meshing force F_m",
                      "state": "meshing state"}


def _time_as_coordinate(group) -> None:
    """The group's ``t`` as the dimension scale of its datasets, so that xarray opens it
    with ``t`` as its coordinate (no phony dimension)."""
    if "t" not in group:
        return
    group["t"].make_scale("t")
    for key in group:
        if key != "t" and group[key].shape == group["t"].shape:
            group[key].dims[0].attach_scale(group["t"])


@dataclass
class TrajectoryResult(TrajectoryPoint):
    """One parameter point, integrated and classified.

    Attributes:
        the point fields (point_fields.POINT_FIELDS: kind, n, pqrs, code, tle, status,
            floquet, zero_one), plain values, inherited from TrajectoryPoint: code is
            ``n-p-q-r-s``, ``chaos``, ``quasi-periodic``, ``unresolved`` or ``diverged``,
            kind an index into conventions.KIND_NAMES, floquet (2,) complex (NaN if not
            periodic).
        params, numerics: what was run; steps_per_period: the S actually used.
        contact_damping: time average of c0 + h ξ·[in contact]; the two Lyapunov
            exponents sum to minus this.
        status: status bits (conventions.STATUS_MEANINGS).
        strobe_t, strobe: times (M,) and states (M, 2) at t = mT in the recorded window.
        sections: per section p, q, r, s, arrays ``t``, ``phase``, ``v``, ``direction`` of
            the stored crossings; n_crossings: all crossings, stored or not.
        history: arrays t, x, v, Fm, state over the last history_periods mesh periods.
        extremes: min/max of x, v and F_m over the recorded window.
        min_distance: per section, the grazing indicator: the smallest distance at which
            an extremum of x turned short of its line (NaN if none did).
    """

    params: ModelParams
    numerics: Numerics
    steps_per_period: int
    contact_damping: float
    strobe_t: np.ndarray
    strobe: np.ndarray
    sections: dict
    n_crossings: dict
    history: dict
    extremes: dict
    min_distance: dict = field(default_factory=dict)
    arch: str = field(default="cpu")

    @property
    def status_text(self) -> str:
        names = [m for bit, m in enumerate(STATUS_MEANINGS) if self.status & (1 << bit)]
        return ",".join(names) or "ok"

    def summary(self) -> str:
        """One line: the code and the top Lyapunov exponent."""
        line = f"{self.code}  TLE = {tle_text(self.tle)}"
        if np.isfinite(self.zero_one):
            line += f"  0-1 test K = {self.zero_one:.2f}"
        if np.all(np.isfinite(self.floquet)):
            line += f"  Floquet multipliers {multipliers_text(self.floquet)}"
        if self.status:
            line += f"  [{self.status_text}]"
        return line

    def engineering_text(self) -> str:
        """One line of the engineering values over the record (analysis.engineering): the
        dynamic factor and F_m's range, the back-side impacts, the RMS of the dynamic
        transmission error and the share of time in each meshing state."""
        if not np.isfinite(self.dynamic_factor):
            return "no engineering values (the motion diverged)"
        shares = ", ".join(f"{share:.1%} {name}" for share, name in
                           zip(self.state_share, STATE_NAMES) if share > 0)
        impacts = (f"back-side impacts {self.impact_rate:.3g} a period, at |v| up to "
                   f"{self.impact_speed:.4g}" if self.impact_rate > 0
                   else "no back-side impact")
        return (f"dynamic factor {self.dynamic_factor:.4f} (F_m from {self.fm_min:.4g} to "
                f"{self.fm_max:.4g}); {impacts}; DTE RMS {self.dte_rms:.4g}; time: {shares}")

    # ------------------------------------------------------------------ I/O

    def save(self, path, extra_attrs: dict | None = None) -> None:
        """Write the HDF5 file described in docs/FILES.md (atomically), with ``extra_attrs``
        (e.g. a batch's provenance) added to the root attributes."""
        with atomic_h5(path) as f:
            attrs = parameter_attributes(self.params, self.numerics, self.steps_per_period)
            point = to_datasets(self.point_fields())
            arrays = {name: point.pop(name) for name in ("floquet/re", "floquet/im")}
            point["kind"] = KIND_NAMES[self.kind]  # by its name
            attrs.update({ATTRIBUTE_NAMES.get(k, k): v.item() if isinstance(v, np.ndarray)
                          else v for k, v in point.items()})
            attrs.update(kind="trajectory", contact_damping=float(self.contact_damping),
                         status_text=self.status_text, arch=self.arch)
            for key, value in self.extremes.items():
                attrs[key] = float(value)
            write_attributes(f, {**attrs, **(extra_attrs or {})})
            dimension_scale(f, "multiplier", np.arange(1, N_MULTIPLIERS + 1, dtype=np.int8))
            write_fields(f, TRAJECTORY_FIELDS, {"poincare/t": self.strobe_t,
                                                "poincare/x": self.strobe[:, 0],
                                                "poincare/v": self.strobe[:, 1],
                                                **arrays}, {})
            _time_as_coordinate(f["poincare"])
            sec = f.create_group("sections")
            for name in SECTIONS:
                s = sec.create_group(name)
                s.attrs["line"] = SECTION_LINES[name]
                s.attrs["level"] = self._section_level(name)
                s.attrs["n_crossings"] = int(self.n_crossings[name])
                s.attrs["min_distance"] = float(self.min_distance[name])
                for key, values in self.sections[name].items():
                    s[key] = values
                    s[key].attrs.update(long_name=f"{SECTION_LONG_NAMES[key]} of each kept "
                                        f"crossing of x = {SECTION_LINES[name]}", units="1")
                _time_as_coordinate(s)
            h = f.create_group("history")
            h.attrs["state_meanings"] = "; ".join(f"{i}: {n}" for i, n in enumerate(STATE_NAMES))
            for key, values in self.history.items():
                h[key] = values
                h[key].attrs.update(long_name=HISTORY_LONG_NAMES[key], units="1")
            if "state" in h:
                h["state"].attrs.update(
                    flag_values=np.arange(len(STATE_NAMES), dtype=np.int8),
                    flag_meanings=" ".join(n.replace(" ", "_") for n in STATE_NAMES))
            _time_as_coordinate(h)

    def _section_level(self, name: str) -> float:
        return section_levels(self.params.Ds, self.params.Dd)[name]

    @classmethod
    def load(cls, path) -> TrajectoryResult:
        """Read a file written by :meth:`save`."""
        with open_results(path, "trajectory") as (f, a):
            params, numerics = model_and_numerics(a)
            sections = {n: {k: f["sections"][n][k][()] for k in f["sections"][n]}
                        for n in SECTIONS}
            n_cross = {n: int(f["sections"][n].attrs["n_crossings"]) for n in SECTIONS}
            distance = {n: float(f["sections"][n].attrs.get("min_distance", np.nan))
                        for n in SECTIONS}  # absent from files of earlier versions
            history = {k: f["history"][k][()] for k in f["history"]}
            poincare = read_fields(f, TRAJECTORY_FIELDS, {"multiplier": N_MULTIPLIERS})
            if poincare["floquet/re"].shape != (2,):  # a file of an earlier version
                poincare["floquet/re"] = poincare["floquet/im"] = np.full(2, np.nan)
            stored = {**{d.name: _point_attribute(a, d) for d in point_field_datasets(())},
                      "kind": kind_index(str(a["classification"])),
                      **{k: poincare[k] for k in ("floquet/re", "floquet/im")}}
            point = {name: point_field(name).one(value)
                     for name, value in from_datasets(stored).items()}
            strobe = np.stack([poincare["poincare/x"], poincare["poincare/v"]], axis=1)
            return cls(
                **point, params=params, numerics=numerics,
                steps_per_period=int(a["steps_per_period"]),
                contact_damping=float(a["contact_damping"]),
                strobe_t=poincare["poincare/t"], strobe=strobe, sections=sections,
                n_crossings=n_cross, history=history,
                extremes={k: float(a[k]) for k in EXTREME_NAMES},
                min_distance=distance, arch=str(a["arch"]),
            )

    def plot(self, path=None):
        """Phase portrait with Poincaré points and the lines ±Ds, ±Dd, the Poincaré
        section, x and its spectrum, and F_m over the last periods (trajectory_plots.plot_trajectory).

        Returns the matplotlib figure; writes it to ``path`` when given."""
        from taichi_gear.mesh.presets import mesh_tables
        from taichi_gear.trajectory_plots import plot_trajectory

        d = mesh_tables(self.params).D
        d_range = (float(d.min()), float(d.max())) if np.ptp(d) > 0 else None
        return plot_trajectory(self, path, d_range=d_range)


def _point_attribute(attrs, dataset):
    """A point field's dataset of a trajectory file, kept as a root attribute (the kind by
    its name, the complex ones as datasets: read apart); a dataset added later is its fill
    in a file of an earlier version."""
    if dataset.name in ("kind", "floquet/re", "floquet/im"):
        return None
    if dataset.name in ADDED_LATER:
        return attrs.get(dataset.name, dataset.fill)
    return attrs[ATTRIBUTE_NAMES.get(dataset.name, dataset.name)]


EXTREME_NAMES = ("x_min", "x_max", "v_min", "v_max", "Fm_min", "Fm_max")


def trajectory(omega: float, F: float, eps: float, *, numerics: Numerics | None = None,
               arch: str | None = None, **options) -> TrajectoryResult:
    """Integrate and classify one parameter point.

    Args:
        omega, F, eps: meshing frequency ω, load F, error coefficient ε (MODEL.md §2).
        numerics: a :class:`Numerics`; its fields may also be given as keywords.
        arch: Taichi arch (``cpu``, ``cuda``, ``vulkan``, ``auto``).
        **options: any other :class:`ModelParams` field (zeta, eps_m, Ds, Dd, model,
            preset, ...) or :class:`Numerics` field (transient, record, x0, ...).

    Example:
        >>> r = trajectory(0.6, 0.1, 0.25)   # doctest: +SKIP
        >>> r.code, r.tle                     # doctest: +SKIP
        ('1-1-1-1-1', -0.043489...)
    """
    model_opts, numerics = split_options(options, numerics)
    return run_trajectory(ModelParams(omega=omega, F=F, eps=eps, **model_opts), numerics,
                          arch=arch)


@writes("out")
def run_trajectory(params: ModelParams, numerics: Numerics, arch: str | None = None, *,
                   out=None, plot=None, progress: Progress | None = None,
                   max_memory_gib: float | None = None,
                   overwrite: bool = False) -> TrajectoryResult:
    """:func:`trajectory` for validated parameter objects (what the CLI calls); the result
    is also saved to ``out`` (HDF5) and drawn to ``plot``, both checked before any work,
    as is the memory it needs (trajectory_needs; at most ``max_memory_gib``, default half
    of what is available). ``progress`` is called with (mesh periods done, in all) on long
    runs. ``out`` is refused while another run writes it, and if it holds another kind of
    our files, unless ``overwrite``."""
    from taichi_gear.engine.runtime import use_arch

    check_outputs(out, plot, kind="trajectory", overwrite=overwrite)
    check_point(params, numerics)
    numerics = with_integrator(params, numerics)
    check_resources(f"a trajectory of {numerics.record:,} recorded periods",
                    *trajectory_needs(params, numerics), out=out,
                    max_memory_gib=max_memory_gib)
    if numerics.phase0 != 0:
        raise ParameterError(f"a trajectory starts at mesh phase 0 (its times and history "
                             f"assume it), got phase0 = {numerics.phase0!r}")
    if arch is not None:
        use_arch(arch)
    result = _integrate(params, numerics, progress)
    if out is not None:
        result.save(out)
    if plot is not None:
        result.plot(plot)
    return result


def trajectory_needs(params: ModelParams, numerics: Numerics) -> tuple[int, int]:
    """(memory, disk) in bytes of a trajectory: the records of every launch of its record
    until they are joined, and the joined record (strobe points and kept crossings); the
    file holds the joined one."""
    steps = numerics.steps_for(params.omega)
    parts = record_parts(numerics.record, launch_periods(steps, numerics), numerics)
    whole = bytes_per_point(numerics, numerics.max_hits)
    one_part = bytes_per_point(numerics.replace(record=max(parts)), numerics.max_hits)
    history = numerics.history_periods * steps * 40
    return whole + len(parts) * one_part + history, whole


def launch_periods(steps: int, numerics: Numerics) -> int:
    """The mesh periods of one launch of a long trajectory: about CHUNK_STEPS RK4 steps
    of ``steps`` a period, and more than the shortest record a launch keeps (2·n_max)."""
    return max(int(CHUNK_STEPS // steps), 2 * numerics.n_max + 1)


def record_parts(record: int, per_launch: int, numerics: Numerics) -> list[int]:
    """The recorded periods of each launch of a trajectory's record: one launch where it
    takes at most ``per_launch`` periods (or twice the shortest part), else equal parts of
    at most that, each at least 2·n_max and history_periods long (the counters' windows
    start in the first part's first n_max periods; the tangent maps and the history are
    the last part's)."""
    longest = max(per_launch, 4 * numerics.n_max, 2 * numerics.history_periods)
    count = -(-record // longest)
    return [record // count + (1 if i < record % count else 0) for i in range(count)]


def _integrate(params: ModelParams, numerics: Numerics,
               progress: Progress | None = None) -> TrajectoryResult:
    """Integrate and classify the point. A long transient runs as several launches of
    about CHUNK_STEPS steps, each from the state the last one ended in (the forcing and
    the mesh are T-periodic, so a launch at t = mT starts where the last one stopped), and
    so does a long record (record_parts, joined by launch.join_records): a long
    trajectory shows progress and answers Ctrl-C between launches."""
    omega, F, eps = params.omega, params.F, params.eps
    steps = numerics.steps_for(omega)
    shortest = 2 * numerics.n_max  # the shortest record a launch may keep
    per_launch = launch_periods(steps, numerics)
    total = numerics.transient + numerics.record
    x0, v0, left = numerics.x0, numerics.v0, numerics.transient
    history = numerics.history_periods > 0
    if numerics.history_periods > total:  # a short run keeps all of it
        numerics = numerics.replace(history_periods=total)
    parts = record_parts(numerics.record, per_launch, numerics)
    if left <= per_launch and len(parts) == 1:  # one launch, seconds at most
        progress = None
    while left > per_launch:  # the same kernel variant as the last launch: no compilation
        part = numerics.replace(transient=per_launch - shortest, record=shortest, x0=x0, v0=v0)
        raw = run_points(point_array(omega, F, eps, x0, v0), params, part, history=history,
                         diagnostics=True)
        x0, v0 = (float(c) for c in raw.final_state[0])
        left -= per_launch
        if progress:
            progress(numerics.transient - left, total)
    records, offset = [], 0
    for i, length in enumerate(parts):
        window = Window(left if i == 0 else 0, length, numerics.n_max, offset, numerics.record)
        raw = run_points(point_array(omega, F, eps, x0, v0), params, numerics, history=history,
                         diagnostics=True, window=window)
        records.append((window, raw))
        x0, v0 = (float(c) for c in raw.final_state[0])
        offset += length
        if progress:
            progress(numerics.transient + offset, total)
    raw = join_records(records)
    classes = classify_run(raw, np.array([omega]), numerics, load=np.array([F]))
    period = params.period
    first = numerics.transient + 1  # strobe m is taken at the end of recorded period m
    sections, n_cross = {}, {}
    for i, name in enumerate(SECTIONS):
        k = min(int(raw.n_hits[0, i]), raw.hit_phase.shape[2])
        cycle = raw.hit_period[0, i, :k] + numerics.transient
        phase = raw.hit_phase[0, i, :k]
        sections[name] = {
            "t": (cycle + phase) * period, "phase": phase, "v": raw.hit_v[0, i, :k],
            "direction": raw.hit_direction[0, i, :k].astype(np.int8),
        }
        n_cross[name] = int(raw.n_hits[0, i])
    history = {}
    if raw.history is not None:
        history = {k: np.asarray(v[0]) for k, v in raw.history.items()}
    from taichi_gear.engine.runtime import ensure_taichi

    return TrajectoryResult(
        params=params, numerics=numerics, steps_per_period=int(raw.steps_per_period[0]),
        **classes.point(0), contact_damping=float(raw.contact_damping[0]),
        strobe_t=(first + np.arange(numerics.record)) * period, strobe=raw.strobe[0],
        sections=sections, n_crossings=n_cross, history=history,
        extremes=dict(zip(EXTREME_NAMES, map(float, raw.extremes[0]))),
        arch=ensure_taichi(),
        min_distance={name: float(raw.graze[0, i]) for i, name in enumerate(SECTIONS)},
    )


#: A periodic orbit by Newton shooting at one point (what ``taichi-gear orbit`` runs), its
#: options checked against their declaration.
run_orbit = ORBIT.takes(orbits.run_orbit)
