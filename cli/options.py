"""The command line's shared pieces: value parsers, choices, the option groups the
commands share (declared once, their defaults those of ModelParams and Numerics) and the
helpers that turn a command's options into library arguments, guard its work and name
its output."""

from __future__ import annotations

import functools
import inspect
from dataclasses import fields
from enum import Enum
from pathlib import Path
from types import SimpleNamespace

import typer

from taichi_gear.errors import UserError
from taichi_gear.jobs.options import REQUIRED, JobOptions
from taichi_gear.params import (
    BACKLASHES,
    COUNTINGS,
    FREE_DAMPINGS,
    INTEGRATORS,
    MODELS,
    PRESETS,
    ModelParams,
    Numerics,
)

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
#: Where sweeps and maps write when no --out is given.
OUTPUTS = Path("outputs")

MODEL_DEFAULTS = {f.name: f.default for f in fields(ModelParams)}
NUMERICS_DEFAULTS = Numerics()


def number(value: str) -> float:
    """Parse a float option, naming the value when it is not a number."""
    try:
        return float(value)
    except ValueError:
        raise typer.BadParameter(f"{value!r} is not a number") from None


def whole(value: str) -> int:
    """Parse an integer option, naming the value when it is not an integer."""
    try:
        return int(value)
    except ValueError:
        raise typer.BadParameter(f"{value!r} is not an integer") from None


#: The parsers of the typed options, which name a bad value in their error.
PARSERS = {float: number, int: whole}


def choices(name: str, values: tuple) -> type[Enum]:
    """The choices of an option, as typer takes them, from the tuple that params checks."""
    return Enum(name, {v: v for v in values}, type=str)


Model, Backlash, FreeDamping, Preset, Counting, Integrator = (
    choices(n, v) for n, v in (("Model", MODELS), ("Backlash", BACKLASHES),
                               ("FreeDamping", FREE_DAMPINGS), ("Preset", PRESETS),
                               ("Counting", COUNTINGS), ("Integrator", INTEGRATORS)))


class Arch(str, Enum):
    auto = "auto"
    cpu = "cpu"
    cuda = "cuda"
    vulkan = "vulkan"


class GearPreset(str, Enum):
    """The presets with a gear geometry (the piecewise preset has none, MODEL.md §8)."""

    paper = "paper"


class StiffnessReference(str, Enum):
    elastic = "elastic"
    comprehensive = "comprehensive"


def fail(message: str) -> None:
    """One line on stderr, exit code 2, no traceback."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(EXIT_BAD_INPUT)


# ---------------------------------------------------------------- shared option groups

#: The model (ModelParams fields other than ω, F, ε that the command line sets).
MODEL_OPTIONS = {
    "preset": (Preset | None, typer.Option(
        None, help="Mesh-parameter tables: piecewise (the model specification's default "
        "dimensionless tables: constant per zone, friction off), or paper (computed from "
        "the paper's gear pair; see `taichi-gear tables`) [default: the model's: "
        "piecewise; paper for published].")),
    "model": (Model, typer.Option(Model(MODEL_DEFAULTS["model"]),
                                  help="Model variant: five-state (the equation of motion of "
                                  "the model specification), traditional (one constant "
                                  "backlash, damping always on, the drive side's stiffness "
                                  "on both sides and no friction), or published (the "
                                  "variant that reproduces the paper's ω-sweep codes best: "
                                  "the paper preset with a constant backlash and damping "
                                  "always on; see docs/PAPER.md). Each sets --backlash, "
                                  "--free-damping and --preset unless they are given.")),
    "backlash": (Backlash | None, typer.Option(
        None, help="The backlash: time-varying (the preset's D(φ): Dd and Ds by zone for "
        "piecewise) or constant (one half-backlash b at every phase) [default: the "
        "model's: time-varying for five-state, constant for traditional and published].")),
    "backlash_value": (float | None, typer.Option(
        None, "--backlash-value", parser=number, help="Half-backlash b of a constant "
        "backlash, dimensionless [default: the phase average of D(φ), "
        "(ε_m − 1)·Dd + (2 − ε_m)·Ds = 0.8305 for piecewise].")),
    "free_damping": (FreeDamping | None, typer.Option(
        None, "--free-damping", help="Damping while the teeth are apart: off (damping "
        "2ζ√k(φ)·x' in contact only) or on (2ζ·x' at all times in its place, as in the "
        "traditional model) [default: the model's: off for five-state, on for traditional "
        "and published].")),
    "zeta": (float, typer.Option(MODEL_DEFAULTS["zeta"], parser=number,
                                 help="Meshing damping ratio ζ (dimensionless).")),
    "Ds": (float, typer.Option(MODEL_DEFAULTS["Ds"], "--Ds", parser=number,
                               help="Half-backlash Ds in the single-tooth zone, "
                               "dimensionless (in units of the characteristic length D_c).")),
    "Dd": (float, typer.Option(MODEL_DEFAULTS["Dd"], "--Dd", parser=number,
                               help="Half-backlash Dd in the double-tooth zone, "
                               "dimensionless (Dd < Ds).")),
}
#: The numerics (Numerics fields that the command line sets).
NUMERICS_OPTIONS = {
    "transient": (int, typer.Option(NUMERICS_DEFAULTS.transient, parser=whole,
                                    help="Transient mesh periods, discarded.")),
    "record": (int, typer.Option(NUMERICS_DEFAULTS.record, parser=whole,
                                 help="Recorded mesh periods (>= 2 * n-max).")),
    "steps_per_period": (int | None, typer.Option(
        NUMERICS_DEFAULTS.steps_per_period, "--steps-per-period", parser=whole,
        help="RK4 steps per mesh period (>= 8) [default: the smallest of 256, 384, 512, 768, "
        "1024, ... with time step 2π/(ω S) <= 0.05]; not used by the exact integrator.")),
    "integrator": (Integrator, typer.Option(Integrator(NUMERICS_DEFAULTS.integrator), help=(
        "exact: the closed form between events, exact to rounding, on tables constant in "
        "each zone (piecewise preset); rk4: event-located RK4 at --steps-per-period; auto: "
        "exact where it applies, else rk4. Files and figures name the one that ran."))),
    "x0": (float, typer.Option(NUMERICS_DEFAULTS.x0, "--x0", parser=number,
                               help="Initial displacement x(0).")),
    "v0": (float, typer.Option(NUMERICS_DEFAULTS.v0, "--v0", parser=number,
                               help="Initial velocity x'(0).")),
    "n_max": (int, typer.Option(NUMERICS_DEFAULTS.n_max, "--n-max", parser=whole,
                                help="Largest period looked for.")),
    "period_tol": (float, typer.Option(
        NUMERICS_DEFAULTS.period_tol, "--period-tol", parser=number,
        help="Strobe points repeat when closer than this in x and v.")),
    "counting": (Counting, typer.Option(
        Counting(NUMERICS_DEFAULTS.counting), help="Convention of p, q, r, s: crossings of the "
        "section lines towards the back side (sections), or entries into the meshing states "
        "(events).")),
    "lyapunov": (bool, typer.Option(NUMERICS_DEFAULTS.lyapunov, "--lyapunov/--no-lyapunov",
                                    help="Compute the top Lyapunov exponent.")),
}
#: The start phase: maps and basins (their strobe points lie in the section t = phase0·T).
PHASE_OPTION = {"phase0": (float, typer.Option(
    NUMERICS_DEFAULTS.phase0, "--phase0", parser=number,
    help="Mesh phase in [0, 1) at which each cell starts from its (x0, v0): the basin lies "
    "in the Poincaré section t = phase0·T mod T."))}
ARCH_OPTION = {"arch": (Arch, typer.Option(Arch.auto, help="Taichi backend (auto: CUDA when "
                                           "present, else CPU)."))}
PLOT = typer.Option(None, "--plot", help="Write the figure to this file (PNG, PDF, SVG).")
OVERWRITE = typer.Option(False, "--overwrite", help="Replace --out even if it holds another "
                         "kind of taichi_gear file (a sweep, a map, ...); without it such a "
                         "file is kept and the run refused.")
MAX_MEMORY = typer.Option(None, "--max-memory", parser=number, help="Memory the run may use, "
                          "in GiB; a larger run is refused before it starts [default: half of "
                          "the memory available].")


def job_group(job: JobOptions) -> dict:
    """The typer options of a job's own options (jobs.options): spelling, type, default
    and help from their declarations; choices as an Enum, a tuple as its text."""
    group = {}
    for option in job:
        if option.choices:
            kind = Enum(option.name.title(), {c: c for c in option.choices}, type=str)
            default = option.default if option.default in (REQUIRED, None) else kind(
                option.default)
            extra = {}
        else:
            kind = str if option.type is tuple else option.type
            default = (option.text(option.default) if option.type is tuple else
                       option.default)
            extra = {"parser": PARSERS[kind]} if kind in PARSERS else {}
        annotation = kind if option.required or option.default is not None else kind | None
        group[option.name] = (annotation, typer.Option(default, option.cli_flag,
                                                       help=option.help, **extra))
    return group


def job_arguments(opts, job: JobOptions) -> dict:
    """The library arguments of a job's options (checked there, with one-line errors)."""
    return job.arguments({name: value.value if isinstance(value, Enum) else value
                          for name in job.names
                          if (value := getattr(opts, name)) is not None})


def with_options(*groups: dict, job: JobOptions | None = None):
    """Add option groups to a command: typer sees them in the signature (the job's own
    options first, then the command's, then the groups), the command gets their values
    as one namespace, ``opts``."""
    if job is not None:
        groups = (job_group(job), *groups)

    def decorate(command):
        signature = inspect.signature(command)
        own = [p for name, p in signature.parameters.items() if name != "opts"]
        added = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=option,
                                   annotation=kind)
                 for group in groups for name, (kind, option) in group.items()]
        if job is not None:  # the job's options lead
            lead = len(job.options)
            own = added[:lead] + [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in own]
            added = added[lead:]

        @functools.wraps(command)
        def run(**values):
            opts = SimpleNamespace(**{name: values.pop(name) for group in groups
                                      for name in group})
            return command(**values, opts=opts)

        run.__signature__ = signature.replace(parameters=own + added)
        return run
    return decorate


def model_of(opts) -> dict:
    """The ModelParams keywords of the model options."""
    return {name: getattr(opts, name).value if isinstance(getattr(opts, name), Enum)
            else getattr(opts, name) for name in MODEL_OPTIONS}


def numerics_of(opts, group: dict = NUMERICS_OPTIONS) -> Numerics:
    """The Numerics of the numerics options of ``group`` and the start phase where the
    command has it (validated there)."""
    names = [*group, *(name for name in PHASE_OPTION if hasattr(opts, name))]
    return Numerics(**{name: getattr(opts, name).value if isinstance(getattr(opts, name), Enum)
                       else getattr(opts, name) for name in names})


def guarded(work, interrupted: str | None = None):
    """Run ``work()``: a user error becomes one ``error:`` line and exit code 2; Ctrl-C
    (or SIGTERM) one ``interrupted:`` line and exit code 130."""
    try:
        return work()
    except UserError as err:
        fail(str(err))
    except OSError as err:  # a write that failed after the checks (disk full, ...)
        fail(str(err))
    except KeyboardInterrupt:
        typer.echo(f"\ninterrupted: {interrupted or 'nothing was written'}", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None


def say_duration(plan, what: str, repeats: int = 1) -> None:
    """Before a large run (its checks passed, its output held): how long it will take
    here, from a calibration of a sample of its cells (jobs.duration), on stderr."""
    from taichi_gear.jobs.duration import duration_note

    note = duration_note(plan, what, repeats)
    if note:
        typer.echo(f"note: {note}", err=True)


def default_out(out: Path | None, name: str) -> Path:
    """Sweeps and maps always keep their results: by default in outputs/."""
    if out is not None:
        return out
    OUTPUTS.mkdir(exist_ok=True)
    return OUTPUTS / name


def progress_display():
    from taichi_gear.progress import ProgressDisplay

    return ProgressDisplay()
