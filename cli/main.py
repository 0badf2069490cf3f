"""``taichi-gear``: a thin typer layer over the taichi_gear library.

Each command parses its options, calls one library function, prints one line and exits
with 0, or prints one ``error: ...`` line and exits with 2. Taichi is imported inside the
commands only, so ``taichi-gear --help`` answers at once.
"""

from __future__ import annotations

import sys
from enum import Enum
from pathlib import Path

import typer

app = typer.Typer(
    name="taichi-gear",
    help="Five-state nonlinear dynamics of spur gear pairs with backlash, on Taichi.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

EXIT_BAD_INPUT = 2
#: click's UsageError, as vendored by typer (the base class of the public BadParameter).
USAGE_ERROR = typer.BadParameter.__mro__[1]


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


class Model(str, Enum):
    five_state = "five-state"
    traditional = "traditional"


class Preset(str, Enum):
    piecewise = "piecewise"
    paper = "paper"


class Counting(str, Enum):
    sections = "sections"
    events = "events"


class AxisName(str, Enum):
    omega = "omega"
    F = "F"
    eps = "eps"


class Direction(str, Enum):
    up = "up"
    down = "down"


class Arch(str, Enum):
    auto = "auto"
    cpu = "cpu"
    cuda = "cuda"
    vulkan = "vulkan"


@app.callback()
def root() -> None:
    """Five-state nonlinear dynamics of spur gear pairs with backlash, on Taichi.

    Run `taichi-gear COMMAND --help` for the options of a command."""


def fail(message: str) -> None:
    """One line on stderr, exit code 2, no traceback."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(EXIT_BAD_INPUT)


# Options shared by the commands (typer accepts the same Option object in several commands).
PRESET = typer.Option(Preset.piecewise, help="Mesh-parameter tables (MODEL.md §8): piecewise, or paper (computed from the paper's gear pair; see `taichi-gear tables`).")
MODEL = typer.Option(Model.five_state, help="Model variant (MODEL.md §2 or §7).")
TRANSIENT = typer.Option(500, parser=whole, help="Transient mesh periods, discarded.")
RECORD = typer.Option(100, parser=whole, help="Recorded mesh periods (>= 2 * n-max).")
STEPS = typer.Option(None, "--steps-per-period", parser=whole,
                     help="RK4 steps per mesh period (>= 8) [default: the smallest of 256, 384, 512, "
                     "768, 1024, ... with time step 2π/(ω S) <= 0.05].")
X0 = typer.Option(1.0, "--x0", parser=number, help="Initial displacement x(0).")
V0 = typer.Option(0.0, "--v0", parser=number, help="Initial velocity x'(0).")
N_MAX = typer.Option(32, "--n-max", parser=whole, help="Largest period looked for.")
PERIOD_TOL = typer.Option(1e-6, "--period-tol", parser=number,
                          help="Strobe points repeat when closer than this in x and v.")
COUNTING = typer.Option(Counting.sections,
                        help="Convention of p, q, r, s: line crossings (MODEL.md §5) or "
                        "state entries (§5.1).")
LYAPUNOV = typer.Option(True, "--lyapunov/--no-lyapunov",
                        help="Compute the top Lyapunov exponent.")
ZETA = typer.Option(0.07, parser=number, help="Meshing damping ratio ζ.")
DS = typer.Option(0.89, "--Ds", parser=number, help="Half-backlash in the single-tooth zone.")
DD = typer.Option(0.79, "--Dd", parser=number, help="Half-backlash in the double-tooth zone.")
ARCH = typer.Option(Arch.auto, help="Taichi backend (auto: CUDA when present, else CPU).")
OUT = typer.Option(None, "--out", help="Write the results to this HDF5 file.")
PLOT = typer.Option(None, "--plot", help="Write the figure to this file (PNG, PDF, SVG).")


def numerics_from(steps_per_period, transient, record, x0, v0, n_max, period_tol, lyapunov,
                  counting: Counting):
    """The Numerics of the options every computing command shares (validated there)."""
    from taichi_gear.params import Numerics

    return Numerics(steps_per_period=steps_per_period, transient=transient, record=record,
                    x0=x0, v0=v0, n_max=n_max, period_tol=period_tol, lyapunov=lyapunov,
                    counting=counting.value)


def checked_steps(params, numerics, omega_min: float) -> None:
    """Refuse too few steps per period for RK4 stability, before any computation."""
    from taichi_gear.presets import mesh_tables
    from taichi_gear.tables import check_step_stability

    check_step_stability(mesh_tables(params), numerics.steps_per_period, omega_min, numerics)


def checked_outputs(*paths: Path | None) -> None:
    """Fail before any computation if an output cannot be written."""
    from taichi_gear.files import check_writable

    for path in paths:
        if path is None:
            continue
        check_writable(path)
        if path.suffix.lower() not in (".h5", ".hdf5", ".nc") and path.suffix:
            from matplotlib.figure import Figure

            formats = Figure().canvas.get_supported_filetypes()
            if path.suffix.lower().lstrip(".") not in formats:
                fail(f"cannot write {str(path)!r}: unknown figure format {path.suffix!r}")


@app.command()
def trajectory(
    omega: float = typer.Option(..., "--omega", parser=number, help="Meshing frequency ω > 0."),
    F: float = typer.Option(..., "--F", parser=number, help="Dimensionless load F."),
    eps: float = typer.Option(..., "--eps", parser=number, help="Error coefficient ε."),
    preset: Preset = PRESET,
    model: Model = MODEL,
    transient: int = TRANSIENT,
    record: int = RECORD,
    steps_per_period: int | None = STEPS,
    x0: float = X0,
    v0: float = V0,
    n_max: int = N_MAX,
    period_tol: float = PERIOD_TOL,
    counting: Counting = COUNTING,
    lyapunov: bool = LYAPUNOV,
    zeta: float = ZETA,
    Ds: float = DS,
    Dd: float = DD,
    out: Path | None = OUT,
    plot: Path | None = PLOT,
    arch: Arch = ARCH,
) -> None:
    """Integrate one parameter point; print its n-p-q-r-s code and top Lyapunov exponent."""
    from taichi_gear.files import OutputError
    from taichi_gear.params import ModelParams, ParameterError

    try:
        params = ModelParams(omega=omega, F=F, eps=eps, zeta=zeta, Ds=Ds, Dd=Dd,
                             model=model.value, preset=preset.value)
        numerics = numerics_from(steps_per_period, transient, record, x0, v0, n_max,
                                 period_tol, lyapunov, counting)
        checked_steps(params, numerics, omega)
        checked_outputs(out, plot)
    except (ParameterError, OutputError) as err:
        fail(str(err))
    from taichi_gear.trajectories import run_trajectory

    _start_taichi(arch)
    result = run_trajectory(params, numerics, arch=arch.value)
    try:
        if out is not None:
            result.save(out)
        if plot is not None:
            result.plot(plot)
    except OSError as err:
        fail(str(err))
    typer.echo(result.summary())


def _fixed(omega, F, eps) -> dict:
    return {k: v for k, v in (("omega", omega), ("F", F), ("eps", eps)) if v is not None}


def _default_out(out: Path | None, name: str) -> Path:
    """Sweeps and maps always keep their results: by default in outputs/."""
    if out is not None:
        return out
    folder = Path("outputs")
    folder.mkdir(exist_ok=True)
    return folder / name


FIXED_OMEGA = typer.Option(None, "--omega", parser=number,
                           help="Fixed meshing frequency ω when it is not swept [default: 1].")
FIXED_F = typer.Option(None, "--F", parser=number, help="Fixed load F [default: 0.1].")
FIXED_EPS = typer.Option(None, "--eps", parser=number,
                         help="Fixed error coefficient ε [default: 0.25].")


@app.command()
def sweep(
    param: AxisName = typer.Option(..., "--param", help="Swept parameter."),
    start: float = typer.Option(..., "--start", parser=number, help="First value."),
    stop: float = typer.Option(..., "--stop", parser=number, help="Last value."),
    num: int = typer.Option(..., "--num", parser=whole, help="Number of values."),
    omega: float | None = FIXED_OMEGA,
    F: float | None = FIXED_F,
    eps: float | None = FIXED_EPS,
    direction: Direction = typer.Option(Direction.up, help="Direction in which the "
                                        "attractor is followed (the paper sweeps F down)."),
    follow: bool = typer.Option(True, "--follow/--no-follow", help="Start each point from "
                                "its neighbour's final state, as bifurcation diagrams do."),
    chunks: int | None = typer.Option(None, "--chunks", parser=whole,
                                      help="Parallel chunks when following [default: 4 per core]."),
    max_hits: int = typer.Option(256, "--max-hits", parser=whole,
                                 help="Crossings kept per section line and point."),
    preset: Preset = PRESET,
    model: Model = MODEL,
    transient: int = TRANSIENT,
    record: int = RECORD,
    steps_per_period: int | None = STEPS,
    x0: float = X0,
    v0: float = V0,
    n_max: int = N_MAX,
    period_tol: float = PERIOD_TOL,
    counting: Counting = COUNTING,
    lyapunov: bool = LYAPUNOV,
    zeta: float = ZETA,
    Ds: float = DS,
    Dd: float = DD,
    out: Path | None = typer.Option(None, "--out", help="HDF5 file [default: "
                                    "outputs/sweep_<param>.h5]."),
    plot: Path | None = PLOT,
    arch: Arch = ARCH,
) -> None:
    """Bifurcation diagram: sweep one of ω, F, ε; print a summary of the codes found."""
    from taichi_gear.axes import Axis
    from taichi_gear.files import OutputError
    from taichi_gear.params import ParameterError

    try:
        axis = Axis(param.value, start, stop, num)
        numerics = numerics_from(steps_per_period, transient, record, x0, v0, n_max,
                                 period_tol, lyapunov, counting)
        if max_hits < 1:
            fail(f"max_hits must be >= 1, got {max_hits!r}")
        if chunks is not None and chunks < 1:
            fail(f"chunks must be >= 1, got {chunks!r}")
        out = _default_out(out, f"sweep_{param.value}.h5")
        checked_outputs(out, plot)
        from taichi_gear.axes import fixed_values
        from taichi_gear.params import ModelParams

        fixed = fixed_values((axis,), _fixed(omega, F, eps))
        for v in (start, stop):
            corner = ModelParams(**{**fixed, param.value: v}, zeta=zeta, Ds=Ds, Dd=Dd,
                                 model=model.value, preset=preset.value)
            checked_steps(corner, numerics, corner.omega)
    except (ParameterError, OutputError) as err:
        fail(str(err))
    from taichi_gear.progress import ProgressBar
    from taichi_gear.sweep import sweep as run_sweep

    _start_taichi(arch)
    result = run_sweep(axis, fixed=fixed, direction=direction.value, follow=follow,
                       numerics=numerics, chunks=chunks, max_hits=max_hits, arch=arch.value,
                       progress=ProgressBar("sweep"), zeta=zeta, Ds=Ds, Dd=Dd,
                       model=model.value, preset=preset.value)
    result.save(out)
    if plot is not None:
        result.plot(plot)
    typer.echo(f"{result.summary()}; wrote {out}")


@app.command("map")
def behaviour_map(
    x: str = typer.Option(..., "--x", help="Horizontal axis name:start:stop:num, e.g. "
                          "omega:0.2:2.0:512."),
    y: str = typer.Option(..., "--y", help="Vertical axis, e.g. F:0.02:0.2:512."),
    omega: float | None = FIXED_OMEGA,
    F: float | None = FIXED_F,
    eps: float | None = FIXED_EPS,
    ics: int = typer.Option(1, "--ics", parser=whole, help="Initial conditions per point, "
                            "each its own thread; coexisting attractors are counted."),
    ics_box: str = typer.Option("-1.5:1.5:-1.5:1.5", "--ics-box",
                                help="Box xmin:xmax:vmin:vmax of the initial conditions."),
    ics_random: bool = typer.Option(False, "--ics-random/--ics-grid",
                                    help="Seeded uniform sample instead of a grid."),
    seed: int = typer.Option(0, "--seed", parser=whole, help="Seed of --ics-random."),
    tile_points: int | None = typer.Option(None, "--tile-points", parser=whole,
                                           help="Threads per tile [default: from memory and "
                                           "backend]."),
    preset: Preset = PRESET,
    model: Model = MODEL,
    transient: int = TRANSIENT,
    record: int = RECORD,
    steps_per_period: int | None = STEPS,
    x0: float = X0,
    v0: float = V0,
    n_max: int = N_MAX,
    period_tol: float = PERIOD_TOL,
    counting: Counting = COUNTING,
    lyapunov: bool = LYAPUNOV,
    zeta: float = ZETA,
    Ds: float = DS,
    Dd: float = DD,
    out: Path | None = typer.Option(None, "--out", help="HDF5 file, written tile by tile "
                                    "[default: outputs/map_<x>_<y>.h5]."),
    plot: Path | None = PLOT,
    arch: Arch = ARCH,
) -> None:
    """Behaviour map: classify every point of a plane of two of ω, F, ε."""
    from taichi_gear.axes import fixed_values, parse_axis
    from taichi_gear.behaviour_map import InitialConditions
    from taichi_gear.files import OutputError
    from taichi_gear.params import ModelParams, ParameterError

    try:
        x_axis, y_axis = parse_axis(x), parse_axis(y)
        fixed = fixed_values((x_axis, y_axis), _fixed(omega, F, eps))
        numerics = numerics_from(steps_per_period, transient, record, x0, v0, n_max,
                                 period_tol, lyapunov, counting)
        try:
            box = tuple(float(b) for b in ics_box.split(":"))
        except ValueError:
            box = ()
        if len(box) != 4:
            fail(f"ics box must read xmin:xmax:vmin:vmax, got {ics_box!r}")
        initial = InitialConditions(ics, box, ics_random, seed)
        if tile_points is not None and tile_points < 1:
            fail(f"tile_points must be >= 1, got {tile_points!r}")
        for ax in (x_axis, y_axis):
            for v in (ax.start, ax.stop):
                corner = ModelParams(**{**fixed, x_axis.name: x_axis.start,
                                        y_axis.name: y_axis.start, ax.name: v},
                                     zeta=zeta, Ds=Ds, Dd=Dd, model=model.value,
                                     preset=preset.value)
                checked_steps(corner, numerics, corner.omega)
        out = _default_out(out, f"map_{x_axis.name}_{y_axis.name}.h5")
        checked_outputs(out, plot)
    except (ParameterError, OutputError) as err:
        fail(str(err))
    from taichi_gear.behaviour_map import behaviour_map as run_map
    from taichi_gear.progress import ProgressBar

    _start_taichi(arch)
    try:
        result = run_map(x_axis, y_axis, fixed=fixed, numerics=numerics, ics=initial, out=out,
                         tile_points=tile_points, arch=arch.value, progress=ProgressBar("map"), zeta=zeta, Ds=Ds, Dd=Dd,
                         model=model.value, preset=preset.value)
    except KeyboardInterrupt:
        typer.echo(f"\ninterrupted: the finished tiles are in {out} (marked incomplete)",
                   err=True)
        raise typer.Exit(130) from None
    if plot is not None:
        result.plot(plot)
    typer.echo(f"{result.summary()}; wrote {out}")


@app.command()
def batch(
    spec: Path = typer.Argument(..., help="A batch spec (TOML): jobs of kind map, sweep or "
                                "trajectory; see examples/batch.toml."),
    resume: bool = typer.Option(False, "--resume", help="Complete the outputs of an "
                                "interrupted run: only missing tiles are computed."),
    workers: int | None = typer.Option(None, "--workers", parser=whole, help="Run the tiles "
                                       "on N local Dask worker processes."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Run the tiles on the "
                                         "Dask cluster at this address, e.g. "
                                         "tcp://host:8786."),
    arch: Arch = ARCH,
) -> None:
    """Many maps, sweeps and trajectories from one spec file, into crash-safe, resumable
    HDF5 files with provenance; locally or on a Dask cluster."""
    from taichi_gear.batch import run_jobs
    from taichi_gear.batch_spec import SpecError, load_spec
    from taichi_gear.executors import DaskExecutor, ExecutorError

    if workers is not None and scheduler is not None:
        fail("give --workers or --scheduler, not both")
    if workers is not None and workers < 1:
        fail(f"workers must be >= 1, got {workers!r}")
    try:
        jobs = load_spec(spec)
        from taichi_gear.batch import check_outputs

        check_outputs(jobs, resume)
    except SpecError as err:
        fail(str(err))
    _start_taichi(arch)
    executor = None
    try:
        if workers is not None or scheduler is not None:
            executor = DaskExecutor(workers=workers, address=scheduler)
            typer.echo(f"running on {executor.description}", err=True)
        lines = run_jobs(jobs, resume=resume, executor=executor, arch=arch.value)
    except (SpecError, ExecutorError) as err:
        fail(str(err))
    except KeyboardInterrupt:
        typer.echo("\ninterrupted: finished tiles are kept; run again with --resume",
                   err=True)
        raise typer.Exit(130) from None
    finally:
        if executor is not None:
            executor.close()
    for line in lines:
        typer.echo(line)


class StiffnessReference(str, Enum):
    elastic = "elastic"
    comprehensive = "comprehensive"


@app.command()
def tables(
    preset: Preset = typer.Option(Preset.paper, help="Preset gear pair (paper: MODEL.md "
                                  "Table 1, torque calibrated to Ds = 0.89, Dd = 0.79)."),
    gear: Path | None = typer.Option(None, "--gear", help="A gear-pair TOML file instead of "
                                     "the preset (fields: docs/MESH.md, example: "
                                     "examples/paper_gear.toml)."),
    reference: StiffnessReference | None = typer.Option(
        None, "--reference", help="Reference stiffness k_av: mean elastic (so thermal and "
        "oil-film compliance bring k below 1) or mean comprehensive (mean k = 1) [default: "
        "elastic, or the gear file's stiffness_reference]."),
    out: Path | None = OUT,
    plot: Path | None = PLOT,
) -> None:
    """Mesh parameters from gear geometry: print the derived geometry, stiffness and
    backlash; write the dimensionless tables and plot them."""
    from taichi_gear.files import OutputError
    from taichi_gear.mesh import GearError, load_gear_file, mesh_cycle
    from taichi_gear.mesh.cycle import paper_cycle

    try:
        checked_outputs(out, plot)
        if gear is not None:
            pair = load_gear_file(gear)
            if reference is not None:
                pair = pair.replace(stiffness_reference=reference.value)
            try:
                cycle = mesh_cycle(pair)
            except GearError as err:
                raise GearError(f"{gear}: {err}") from None
        elif preset == Preset.paper:
            cycle = paper_cycle((reference or StiffnessReference.elastic).value)
        else:
            fail("the piecewise preset has no gear geometry (MODEL.md §8); use --preset "
                 "paper or --gear FILE.toml")
    except (GearError, OutputError) as err:
        fail(str(err))
    typer.echo(cycle.summary())
    try:
        if out is not None:
            from taichi_gear.mesh.files import save_cycle

            save_cycle(cycle, out)
            typer.echo(f"wrote {out}")
        if plot is not None:
            from taichi_gear.plotting import plot_mesh_cycle

            plot_mesh_cycle(cycle, plot)
            typer.echo(f"wrote {plot}")
    except OSError as err:
        fail(str(err))


@app.command()
def plot(
    path: Path = typer.Argument(..., help="A trajectory, sweep, map or tables file."),
    out: Path | None = typer.Option(None, "--out", help="Figure file [default: the input "
                                    "with .png]."),
) -> None:
    """Draw the figure of a trajectory, sweep, map or tables file."""
    from taichi_gear.files import OutputError
    from taichi_gear.results import load

    target = out or path.with_suffix(".png")
    try:
        result = load(path)
        checked_outputs(target)
    except (OSError, ValueError) as err:
        if isinstance(err, OutputError):
            fail(str(err))
        fail(f"cannot read {str(path)!r}: {err}")
    result.plot(target)
    typer.echo(f"wrote {target}")


@app.command()
def bench(
    size: int = typer.Option(64, "--size", parser=whole, help="Map of size × size points."),
    arch: Arch = ARCH,
) -> None:
    """Throughput of the engine on the benchmark workload (events vs bare stepping)."""
    if size < 1:
        fail(f"size must be >= 1, got {size!r}")
    from taichi_gear.benchmark import RECORD, STEPS, TRANSIENT, throughput

    used = _start_taichi(arch)
    import os

    typer.echo(f"{size}×{size} ω×F map, {TRANSIENT} + {RECORD} mesh periods, {STEPS} steps per "
               f"period; arch {used}, {os.cpu_count()} CPU threads")
    rows = throughput(size, arch.value)
    for r in rows:
        typer.echo(f"  Lyapunov {'on ' if r['lyapunov'] else 'off'}  {r['scheme']:14} "
                   f"{r['seconds']:7.2f} s  {r['msteps_per_s']:7.1f} Msteps/s")
    for on in (True, False):
        full, bare = (next(r for r in rows if r["lyapunov"] == on and r["scheme"] == s)
                      for s in ("event-located", "bare stepping"))
        typer.echo(f"  Lyapunov {'on ' if on else 'off'}: event location and sections cost "
                   f"{100 * (full['seconds'] / bare['seconds'] - 1):+.0f}% over bare stepping")
    typer.echo("for NumPy, Numba and C side by side: python -m benchmarks.bench (in the "
               "repository)")


def _start_taichi(arch: Arch) -> str:
    from taichi_gear.runtime import BackendError, ensure_taichi

    try:
        return ensure_taichi(arch.value)
    except BackendError as err:
        fail(str(err))


def _stop_on_sigterm(signum, frame):
    """SIGTERM stops a long run like Ctrl-C: finished tiles are kept and the file closed."""
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Console entry point: usage errors become one ``error:`` line and exit code 2."""
    import signal

    signal.signal(signal.SIGTERM, _stop_on_sigterm)
    try:
        code = app(args=argv, prog_name="taichi-gear", standalone_mode=False)
    except typer.Abort:
        typer.echo("error: interrupted", err=True)
        return 130
    except USAGE_ERROR as err:
        if type(err).__name__ == "NoArgsIsHelpError":  # bare `taichi-gear`: show the help
            typer.echo(err.format_message())
            return 0
        typer.echo(f"error: {err.format_message()}", err=True)
        return EXIT_BAD_INPUT
    return code if isinstance(code, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
