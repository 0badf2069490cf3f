"""The options of each job, declared once.

A job (trajectory, orbit, sweep, map) is set by the model (:class:`ModelParams`), the
numerics (:class:`Numerics`) and options of its own: the swept axis, the direction, the
initial-condition box, the Newton tolerance... Each of those is declared here once, with its
type, default, check and help, and everything else is derived from the declaration:

* the command line's options (``cli/main.py``: their spelling, type, default, help);
* a batch spec's keys per job kind, their types, defaults and checks (:mod:`.batch_spec`);
* the library functions' keywords: :meth:`JobOptions.takes` verifies, when the function is
  defined, that its keywords and defaults are the declared ones, and checks the values of
  each call before any work, with the same one-line errors as the CLI and the batch.

Options whose library argument is built from several of them (a sweep's ``param``,
``start``, ``stop``, ``num`` make its Axis; a map's ``ics*`` its InitialConditions) say so by
``library=False``; the job's :meth:`JobOptions.arguments` builds them.
"""

from __future__ import annotations

import functools
import inspect
import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass

from taichi_gear.analysis.orbits import MAX_ITERATIONS, NEWTON_TOL
from taichi_gear.axes import DEFAULT_FIXED, Axis, parse_axis
from taichi_gear.conventions import AXIS_PARAMETERS, STATE_AXES
from taichi_gear.params import IC_BOX, InitialConditions, Numerics, ParameterError

#: The default of an option that must be given.
REQUIRED = ...
#: Crossings kept per section line and point in a sweep (both directions).
SWEEP_MAX_HITS = 256
#: Width in the parameter to which a sweep locates its bifurcations.
BIFURCATION_TOL = 1e-9
DIRECTIONS = ("up", "down")

TYPE_WORDS = {int: "an integer", float: "a number", bool: "true or false", str: "text"}


@dataclass(frozen=True)
class Option:
    """One option of a job.

    Attributes:
        name: the batch key and, unless ``library`` says otherwise, the library keyword.
        type: int, float, bool, str, or tuple (``length`` numbers; text ``a:b:...`` on the
            command line).
        default: its value when not given (REQUIRED: must be given; None: decided by the
            job, as ``help`` says).
        help: the command line's help, which the docs repeat.
        choices: the values allowed, if only some are.
        minimum, exclusive: the smallest value allowed (excluded when ``exclusive``).
        flag: the command line's spelling, e.g. ``--follow/--no-follow`` (default ``--``
            and the name, ``_`` written ``-``).
        library: whether the library function has a keyword of this name (False: its
            argument is built from several options by JobOptions.arguments).
        length, form: the number of entries of a tuple, and how it reads on the command
            line (e.g. ``xmin:xmax:vmin:vmax``).
    """

    name: str
    type: type
    default: object
    help: str
    choices: tuple = ()
    minimum: float | None = None
    exclusive: bool = False
    flag: str | None = None
    library: bool = True
    length: int = 0
    form: str = ""

    @property
    def cli_flag(self) -> str:
        return self.flag or "--" + self.name.replace("_", "-")

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def check(self, value):
        """``value`` in this option's type (an integer may stand for a float, a list for a
        tuple), or a ParameterError that names the option and the value."""
        if value is None and self.default is None:
            return None
        want = self.type
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if want is tuple:
            return self._check_tuple(value)
        if want is int and isinstance(value, numbers.Integral) and not isinstance(value, bool):
            value = int(value)  # a NumPy integer too
        if (want is int and isinstance(value, bool)) or not isinstance(value, want):
            raise ParameterError(f"{self.name} must be {TYPE_WORDS[want]}, got {value!r}")
        if want is float and not math.isfinite(value):
            raise ParameterError(f"{self.name} must be a finite number, got {value!r}")
        if self.choices and value not in self.choices:
            raise ParameterError(f"{self.name} must be one of {', '.join(self.choices)}, "
                                 f"got {value!r}")
        if self.minimum is not None and (value < self.minimum or
                                         (self.exclusive and value == self.minimum)):
            sign = ">" if self.exclusive else ">="
            raise ParameterError(f"{self.name} must be {sign} {self.minimum:g}, got {value!r}")
        return value

    def _check_tuple(self, given) -> tuple:
        value = from_text(given) if isinstance(given, str) else given
        ok = (isinstance(value, (list, tuple)) and len(value) == self.length and
              all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                  for v in value))
        if not ok:
            raise ParameterError(f"{self.name} must be {self.length} numbers {self.form}, "
                                 f"got {given!r}")
        return tuple(float(v) for v in value)

    def text(self, value) -> str:
        """``value`` as the command line writes it."""
        if self.type is tuple:
            return ":".join(f"{v:g}" for v in value)
        return str(value)


def from_text(text: str) -> tuple:
    """``a:b:c:d`` as numbers (a tuple option on the command line); unchanged if not."""
    try:
        return tuple(float(b) for b in text.split(":"))
    except ValueError:
        return (text,)


@dataclass(frozen=True)
class JobOptions:
    """The own options of one job, and how they become the library call's arguments.

    ``build`` takes the checked values by name and returns the library arguments that
    several options make together (e.g. ``axis``); the options with ``library`` set pass
    through as they are."""

    job: str
    options: tuple
    build: Callable | None = None

    def __iter__(self):
        return iter(self.options)

    def __getitem__(self, name: str) -> Option:
        for option in self.options:
            if option.name == name:
                return option
        raise KeyError(name)

    @property
    def names(self) -> tuple:
        return tuple(o.name for o in self.options)

    def checked(self, values: dict) -> dict:
        """Every option's value (given or default), checked; a missing required one is a
        ParameterError naming it."""
        out = {}
        for option in self.options:
            if option.name in values:
                out[option.name] = option.check(values[option.name])
            elif option.required:
                raise ParameterError(f"{option.name} missing: a {self.job} needs "
                                     + ", ".join(o.name for o in self if o.required))
            else:
                out[option.name] = option.default
        return out

    def arguments(self, values: dict) -> dict:
        """The library call's keywords from the options' values (checked first)."""
        checked = self.checked(values)
        out = {o.name: checked[o.name] for o in self.options if o.library}
        if self.build is not None:
            out.update(self.build(checked))
        return out

    def takes(self, function: Callable) -> Callable:
        """Declare ``function`` the library side of this job. When it is defined, its
        keywords and defaults must be the declared options' (a TypeError otherwise: the
        two cannot drift apart); on each call the declared keywords are checked before it
        runs."""
        signature = inspect.signature(function)
        for option in self.options:
            if not option.library:
                continue
            parameter = signature.parameters.get(option.name)
            if parameter is None:
                raise TypeError(f"{function.__qualname__} lacks the {self.job} option "
                                f"{option.name!r}")
            declared = inspect.Parameter.empty if option.required else option.default
            if parameter.default != declared:
                raise TypeError(f"{function.__qualname__}: default of {option.name!r} is "
                                f"{parameter.default!r}, declared {declared!r}")
        by_keyword = {o.name: o for o in self.options if o.library}

        @functools.wraps(function)
        def checked_call(*args, **kwargs):
            bound = signature.bind(*args, **kwargs)
            for name, value in bound.arguments.items():
                if name in by_keyword:
                    bound.arguments[name] = by_keyword[name].check(value)
            return function(*bound.args, **bound.kwargs)

        checked_call.options = self
        return checked_call


def check_map_job(x: Axis, y: Axis, numerics: Numerics, safe: str = "drive") -> None:
    """The options of a map as a user gives them (the command line, a batch job) that the
    map would ignore: the start state ``--x0``/``--v0`` along an axis of the initial
    state, and ``safe`` on a map that is not a basin. A ParameterError names the option.
    (The library's own callers, e.g. the explorer's basin of a map's point, pass a map's
    numerics whole.)"""
    defaults = Numerics()
    for axis in (x, y):
        if axis.name in STATE_AXES:
            given = getattr(numerics, axis.name)
            if given != getattr(defaults, axis.name):
                raise ParameterError(f"{axis.name} is an axis of the map, so --{axis.name} "
                                     f"{given!r} would be ignored: leave it out")
    if safe != "drive" and {x.name, y.name} != set(STATE_AXES):
        raise ParameterError(f"--safe {safe!r} applies to a basin (axes x0 and v0); this map "
                             f"is over {x.name} × {y.name}: leave it out")


# ---------------------------------------------------------------- the declarations


#: One parameter point (a trajectory, an orbit): ModelParams' ω, F, ε.
POINT = (Option("omega", float, REQUIRED, "Meshing frequency ω > 0, dimensionless: the mesh "
                "frequency over the gear pair's natural frequency ω_n (mesh period 2π/ω in "
                "the time t = ω_n τ).", flag="--omega", library=False),
         Option("F", float, REQUIRED, "Load F, dimensionless (the mean transmitted force).",
                flag="--F", library=False),
         Option("eps", float, REQUIRED, "Transmission-error coefficient ε, dimensionless "
                "(the excitation ε ω² cos ωt).", flag="--eps", library=False))


def _point(values: dict) -> dict:
    return {name: values[name] for name in ("omega", "F", "eps")}


#: The two of ω, F, ε that a sweep does not run along, or the one a map does not.
FIXED = tuple(
    Option(name, float, None, f"Fixed {what} when it is not an axis [default: "
           f"{DEFAULT_FIXED[name]:g}].", flag=f"--{name}", library=False)
    for name, what in (("omega", "meshing frequency ω"), ("F", "load F"),
                       ("eps", "error coefficient ε")))


def _fixed(values: dict) -> dict:
    return {"fixed": {name: values[name] for name in ("omega", "F", "eps")
                      if values.get(name) is not None}}


def _sweep_build(values: dict) -> dict:
    return {"axis": Axis(values["param"], values["start"], values["stop"], values["num"]),
            **_fixed(values)}


def _map_build(values: dict) -> dict:
    axes = {}
    for key in ("x", "y"):
        try:
            axes[key] = parse_axis(values[key])
        except ParameterError as err:
            raise ParameterError(f"{key} {err}") from None
    return {**axes, **_fixed(values),
            "ics": InitialConditions(values["ics"], values["ics_box"], values["ics_random"],
                                     values["seed"])}


TRAJECTORY = JobOptions("trajectory", POINT, _point)

ORBIT = JobOptions("orbit", (
    *POINT,
    Option("n", int, REQUIRED, "Period sought, in mesh periods (1 <= n <= --n-max).",
           minimum=1),
    Option("transient", int, 0, "Mesh periods simulated from (x0, v0) before Newton's "
           "method starts.", minimum=0),
    Option("tol", float, NEWTON_TOL, "Converged when |P^n(z) - z| <= this.", minimum=0,
           exclusive=True),
    Option("max_iterations", int, MAX_ITERATIONS, "Newton steps at most.", minimum=1),
), _point)

SWEEP = JobOptions("sweep", (
    Option("param", str, REQUIRED, "Swept parameter.", choices=AXIS_PARAMETERS, library=False),
    Option("start", float, REQUIRED, "First value.", library=False),
    Option("stop", float, REQUIRED, "Last value.", library=False),
    Option("num", int, REQUIRED, "Number of values.", library=False),  # Axis checks it
    *FIXED,
    Option("direction", str, None, "Direction in which the attractor is followed; it must "
           "agree with --start and --stop (the paper sweeps F down: --start 0.2 --stop "
           "0.02) [default: from start to stop].", choices=DIRECTIONS),
    Option("follow", bool, True, "Start each point from its neighbour's final state, as "
           "bifurcation diagrams do.", flag="--follow/--no-follow"),
    Option("chunks", int, None, "Parallel chunks when following; 1 is the strictly "
           "sequential sweep [default: 32, on any machine].", minimum=1),
    Option("max_hits", int, SWEEP_MAX_HITS, "Crossings kept per section line and point.",
           minimum=1),
    Option("bifurcations", bool, True, "Continue the periodic orbits met and locate their "
           "bifurcations; name every change of code.",
           flag="--bifurcations/--no-bifurcations"),
    Option("bifurcation_tol", float, None, "Locate bifurcations to this width in the "
           f"parameter [default: {BIFURCATION_TOL:g}].", minimum=0, exclusive=True),
    Option("fixed_transient", bool, False, "With --no-follow: run every point the whole "
           "--transient and --record, as before stages (default: a point that settles on a "
           "periodic orbit, confirmed by Newton shooting, stops its transient early and "
           "records its orbit).", flag="--fixed-transient/--staged"),
), _sweep_build)

MAP = JobOptions("map", (
    Option("x", str, REQUIRED, "Horizontal axis name:start:stop:num, e.g. omega:0.2:2.0:512; "
           "the name one of omega, F, eps, x0, v0 (x0 and v0: a map over the initial "
           "state, a basin).", library=False),
    Option("y", str, REQUIRED, "Vertical axis, e.g. F:0.02:0.2:512.", library=False),
    *FIXED,
    # the count and the seed are checked by InitialConditions
    Option("ics", int, 1, "Initial conditions per point, each its own thread; coexisting "
           "attractors are counted.", library=False),
    Option("ics_box", tuple, IC_BOX, "Box xmin:xmax:vmin:vmax of the initial conditions.",
           length=4, form="xmin:xmax:vmin:vmax", library=False),
    Option("ics_random", bool, False, "Seeded uniform sample instead of a grid.",
           flag="--ics-random/--ics-grid", library=False),
    Option("seed", int, 0, "Seed of --ics-random.", library=False),
    Option("tile_points", int, None, "Threads per tile [default: from memory and backend].",
           minimum=1),
    Option("fixed_transient", bool, False, "Run every point the whole --transient and "
           "--record, as before stages, bit for bit (default: a point that settles on a "
           "periodic orbit, confirmed by Newton shooting, stops early; --transient stays the "
           "upper bound).", flag="--fixed-transient/--staged"),
    Option("safe", str, "drive", "On a basin (x0 x v0): the meshing states whose motions are "
           "safe, comma-separated from drive, disengaged, single-back, double-back (back: "
           "both back-side states); the safe-basin fraction is the share of initial states "
           "whose attractor visits no other."),
    # traced by jobs.map_curves once the tiles are in, into the final file (the CLI passes
    # it to behaviour_map as its finishing, the batch to the map's file; not a map keyword)
    Option("curves", bool, False, "Then trace the map's bifurcation curves into its file, "
           "as `taichi-gear curves` does (and draw them in the figure).",
           flag="--curves/--no-curves", library=False),
), _map_build)

def _basins_build(values: dict) -> dict:
    grid = []
    for name in ("x0", "v0"):
        try:
            grid.append(parse_axis(f"{name}:{values[name + '_grid']}"))
        except ParameterError as err:
            raise ParameterError(f"--{name} {err}") from None
    return {"param": Axis(values["param"], values["start"], values["stop"], values["num"]),
            "grid": tuple(grid), **_fixed(values)}


BASINS = JobOptions("basins", (
    Option("param", str, REQUIRED, "Parameter along which the basins are computed.",
           choices=AXIS_PARAMETERS, library=False),
    Option("start", float, REQUIRED, "First value.", library=False),
    Option("stop", float, REQUIRED, "Last value.", library=False),
    Option("num", int, REQUIRED, "Number of values.", library=False),
    *FIXED,
    Option("x0_grid", str, "-1.5:1.5:64", "Initial displacements start:stop:num.",
           flag="--x0", library=False),
    Option("v0_grid", str, "-1.5:1.5:64", "Initial velocities start:stop:num.",
           flag="--v0", library=False),
    Option("safe", str, "drive", MAP["safe"].help.replace("On a basin (x0 x v0): the", "The")),
    MAP["fixed_transient"],
    Option("resume", bool, False, "Go on with the interrupted file at --out (its finished "
           "values are kept).", flag="--resume/--no-resume"),
    Option("tile_points", int, None, "Threads per tile [default: from memory and backend].",
           minimum=1),
), _basins_build)

#: The jobs a batch spec runs, by their ``kind``.
BATCH_JOBS = {"map": MAP, "sweep": SWEEP, "trajectory": TRAJECTORY}
