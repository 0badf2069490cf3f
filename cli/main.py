"""``taichi-gear``: a thin typer layer over the taichi_gear library.

Each command parses its options, calls one library function, prints one line and exits
with 0, or prints one ``error: ...`` line and exits with 2 (any
:class:`taichi_gear.errors.UserError`). The options the commands share are declared once,
in groups whose defaults are those of :class:`~taichi_gear.params.ModelParams` and
:class:`~taichi_gear.params.Numerics`. Taichi is imported inside the library's computations
only, so ``taichi-gear --help`` answers at once.
"""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from taichi_gear.jobs.options import BASINS, MAP, ORBIT, SWEEP, TRAJECTORY
from taichi_gear.params import ModelParams
from taichi_gear_cli.options import (
    ARCH_OPTION,
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    MAX_MEMORY,
    MODEL_OPTIONS,
    NUMERICS_DEFAULTS,
    NUMERICS_OPTIONS,
    OVERWRITE,
    PHASE_OPTION,
    PLOT,
    GearPreset,
    StiffnessReference,
    default_out,
    fail,
    guarded,
    job_arguments,
    model_of,
    numerics_of,
    progress_display,
    say_duration,
    whole,
    with_options,
)
from taichi_gear_cli.stopping import INTERRUPTED, is_explore

app = typer.Typer(
    name="taichi-gear",
    help="Five-state nonlinear dynamics of spur gear pairs with backlash, on Taichi.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

#: click's UsageError, as vendored by typer (the base class of the public BadParameter).
USAGE_ERROR = typer.BadParameter.__mro__[1]


@app.callback()
def root() -> None:
    """Five-state nonlinear dynamics of spur gear pairs with backlash, on Taichi.

    Run `taichi-gear COMMAND --help` for the options of a command."""


# ---------------------------------------------------------------- commands


@app.command(short_help="One parameter point: its code and top Lyapunov exponent.")
@with_options(MODEL_OPTIONS, NUMERICS_OPTIONS, ARCH_OPTION, job=TRAJECTORY)
def trajectory(
    out: Path | None = typer.Option(None, "--out", help="Write the results to this HDF5 file "
                                    "(without it, no file is written)."),
    plot: Path | None = PLOT,
    overwrite: bool = OVERWRITE,
    max_hits: int = typer.Option(NUMERICS_DEFAULTS.max_hits, "--max-hits", parser=whole,
                                 help="Crossings kept per section line over the record "
                                 "(their number stays exact beyond)."),
    max_memory: float | None = MAX_MEMORY,
    opts=None,
) -> None:
    """Integrate one parameter point; print its n-p-q-r-s code and top Lyapunov exponent."""
    from taichi_gear.jobs.trajectories import run_trajectory

    def work():
        numerics = numerics_of(opts).replace(max_hits=max_hits)
        with progress_display() as display:
            return run_trajectory(ModelParams(**job_arguments(opts, TRAJECTORY),
                                              **model_of(opts)),
                                  numerics, arch=opts.arch.value, out=out, plot=plot,
                                  progress=display.task("trajectory", "periods"),
                                  max_memory_gib=max_memory, overwrite=overwrite)

    result = guarded(work)
    typer.echo(result.summary())
    typer.echo(result.engineering_text())


#: The numerics an orbit's Newton shooting uses (the start, the integrator and its step
#: grid, the counting).
ORBIT_NUMERICS = {name: NUMERICS_OPTIONS[name] for name in (
    "integrator", "steps_per_period", "x0", "v0", "n_max", "counting")}


@app.command(short_help="A periodic orbit by Newton shooting: its code and multipliers.")
@with_options(MODEL_OPTIONS, ORBIT_NUMERICS, ARCH_OPTION, job=ORBIT)
def orbit(
    out: Path | None = typer.Option(None, "--out", help="Write the orbit to this HDF5 file."),
    overwrite: bool = OVERWRITE,
    opts=None,
) -> None:
    """Solve P^n(z) = z by Newton's method on the kernel's monodromy, from (x0, v0) or
    from where --transient periods of simulation end; print the orbit's code, Floquet
    multipliers, stable or saddle, and the iterations. Exit code 1 when it does not
    converge (the file, if asked for, says so)."""
    from taichi_gear.jobs.trajectories import run_orbit

    def work():
        own = job_arguments(opts, ORBIT)
        point = {name: own.pop(name) for name in ("omega", "F", "eps")}
        return run_orbit(ModelParams(**point, **model_of(opts)),
                         numerics_of(opts, ORBIT_NUMERICS), arch=opts.arch.value, out=out,
                         overwrite=overwrite, **own)

    result = guarded(work)
    typer.echo(result.summary())
    if not result.converged:
        raise typer.Exit(1)


@app.command(short_help="Bifurcation diagram along one of ω, F, ε.")
@with_options(MODEL_OPTIONS, NUMERICS_OPTIONS, ARCH_OPTION, job=SWEEP)
def sweep(
    out: Path | None = typer.Option(None, "--out", help="HDF5 file [default: "
                                    "outputs/sweep_<param>.h5]."),
    plot: Path | None = PLOT,
    overwrite: bool = OVERWRITE,
    max_memory: float | None = MAX_MEMORY,
    opts=None,
) -> None:
    """Bifurcation diagram: sweep one of ω, F, ε; print a summary of the codes found and
    the table of located bifurcations."""
    from taichi_gear.jobs.sweep import sweep as run_sweep
    from taichi_gear.jobs.sweep import sweep_direction

    def work():
        own = job_arguments(opts, SWEEP)
        own["direction"] = sweep_direction(own["axis"], own["direction"])
        target = default_out(out, f"sweep_{own['axis'].name}.h5")
        with progress_display() as display:
            result = run_sweep(**own, numerics=numerics_of(opts), arch=opts.arch.value,
                               out=target, plot=plot, progress=display.task("sweep"),
                               max_memory_gib=max_memory,
                               branch_progress=display.task("branches", "stages"),
                               overwrite=overwrite, **model_of(opts))
        return result, target

    from taichi_gear.analysis.bifurcations import table

    result, target = guarded(work)
    typer.echo(f"{result.summary()}; wrote {target}")
    if opts.bifurcations:
        typer.echo(table(result.bifurcations, result.param))


@app.command("map", short_help="Behaviour map over two of ω, F, ε, x0, v0.")
@with_options(MODEL_OPTIONS, NUMERICS_OPTIONS, PHASE_OPTION, ARCH_OPTION, job=MAP)
def behaviour_map(
    out: Path | None = typer.Option(None, "--out", help="HDF5 file, written tile by tile "
                                    "[default: outputs/map_<x>_<y>.h5]."),
    plot: Path | None = PLOT,
    overwrite: bool = OVERWRITE,
    max_memory: float | None = MAX_MEMORY,
    resume: bool = typer.Option(False, "--resume", help="Go on with the interrupted map "
                                "at --out, run with the same options: its finished tiles, "
                                "and the finished stages of the tile it was in, are kept."),
    opts=None,
) -> None:
    """Behaviour map: classify every point of a plane of two of ω, F, ε."""
    from taichi_gear.jobs.maps import behaviour_map as run_map
    from taichi_gear.jobs.options import check_map_job

    own = guarded(lambda: job_arguments(opts, MAP))
    guarded(lambda: check_map_job(own["x"], own["y"], numerics_of(opts), own["safe"]))
    with_curves = opts.curves
    if with_curves:  # refused before the map is computed, not after
        from taichi_gear.jobs.map_curves import curves_problem

        problem = curves_problem(own["x"], own["y"], "--curves: this is a")
        if problem:
            fail(problem)
    target = default_out(out, f"map_{own['x'].name}_{own['y'].name}.h5")
    if with_curves:  # its figure is drawn after the curves: its format checked now
        from taichi_gear.files.hdf5 import check_outputs

        guarded(lambda: check_outputs(plot=plot))

    traced = {}

    def work():
        with progress_display() as display:
            def curves_of(result):  # traced before the file is finished, written into it
                from taichi_gear.jobs.map_curves import traced_curves

                found, elapsed, write = traced_curves(
                    result, progress=display.task("curves", "boundaries"))
                traced.update(found=found, elapsed=elapsed)
                return (write,)

            return run_map(**own, numerics=numerics_of(opts), out=target,
                           plot=None if with_curves else plot, arch=opts.arch.value,
                           progress=display.task("map"), max_memory_gib=max_memory,
                           resume=resume, overwrite=overwrite, **model_of(opts),
                           announce=lambda plan: say_duration(
                               plan, f"the {own['x'].num}×{own['y'].num} map"),
                           finishing=curves_of if with_curves else None)

    result = guarded(work, f"the finished tiles are in {target} (marked incomplete); go on "
                     "with --resume")
    typer.echo(f"{result.summary()}; wrote {target}")
    if with_curves:
        _say_curves(traced["found"], traced["elapsed"], target)
        if plot is not None:
            from taichi_gear.jobs.results import replot

            guarded(lambda: replot(target, plot))


#: The numerics of a basins run: its grid gives the initial states.
BASIN_NUMERICS = {k: v for k, v in NUMERICS_OPTIONS.items() if k not in ("x0", "v0")}


@app.command(short_help="Basins of attraction along one of ω, F, ε: their fractions.")
@with_options(MODEL_OPTIONS, BASIN_NUMERICS, PHASE_OPTION, ARCH_OPTION, job=BASINS)
def basins(
    out: Path | None = typer.Option(None, "--out", help="HDF5 file, written value by value "
                                    "[default: outputs/basins_<param>.h5]."),
    plot: Path | None = PLOT,
    overwrite: bool = OVERWRITE,
    opts=None,
) -> None:
    """A basin of attraction over (x0, v0) at each value of a parameter; its attractors
    identified by their orbits and matched from one value to the next; basin fractions,
    basin entropies and the safe-basin fraction per value."""
    from taichi_gear.jobs.basin_sweep import basin_fractions

    own = guarded(lambda: job_arguments(opts, BASINS))
    target = default_out(out, f"basins_{own['param'].name}.h5")

    def work():
        with progress_display() as display:
            return basin_fractions(**own, numerics=numerics_of(opts, BASIN_NUMERICS),
                                   out=target, plot=plot, arch=opts.arch.value,
                                   progress=display.task("basins"), overwrite=overwrite,
                                   announce=lambda plan: say_duration(
                                       plan, f"the basins of {own['param'].num} values",
                                       own["param"].num),
                                   **model_of(opts))

    result = guarded(work, f"the finished values are in {target} (marked incomplete); go on "
                     "with --resume")
    typer.echo(f"{result.summary()}; wrote {target}")


@app.command(short_help="The bifurcation curves of a map, traced into its file.")
def curves(
    path: Path = typer.Argument(..., metavar="FILE", help="A finished map file."),
    list_only: bool = typer.Option(False, "--list", help="Print the curves the file holds; "
                                   "trace nothing."),
    at: list[str] = typer.Option([], "--at", metavar="NAME=VALUE",
                                 help="Where the file's curves cross this value of one of "
                                 "the map's parameters (e.g. F=0.1; repeat for more), "
                                 "solved on each curve's extended system, ± its error; "
                                 "added to the file's curves/crossings table. Traces "
                                 "nothing."),
    tol: float = typer.Option(1e-10, "--tol", help="The tolerance of --at's crossings on "
                              "the extended system."),
) -> None:
    """Trace the period-doubling, fold and grazing curves across a map's plane, from
    seeds where neighbouring cells differ in code, and write them into the map file's
    `curves` group; print one line per curve."""
    from taichi_gear.jobs.map_curves import curve_lines, stored_curves

    if at:
        from taichi_gear.jobs.map_curves import crossing_lines, curve_crossings

        found = guarded(lambda: curve_crossings(path, at, tol=tol), f"{path} is unchanged")
        for line in crossing_lines(found, at):
            typer.echo(line)
        typer.echo(f"wrote them into {path} (curves/crossings)")
        return
    if list_only:
        table = guarded(lambda: stored_curves(path))
        for line in curve_lines(table):
            typer.echo(line)
        return

    _trace_curves(path)


def _trace_curves(path: Path) -> None:
    """Trace the curves of the map file at ``path`` into it, and say what was found."""
    from taichi_gear.jobs.map_curves import map_file_curves

    def work():
        with progress_display() as display:
            return map_file_curves(path, progress=display.task("curves", "boundaries"))

    found, elapsed = guarded(work, f"{path} is unchanged")
    _say_curves(found, elapsed, path)


def _say_curves(found, elapsed: float, path: Path) -> None:
    """One line: the curves found, by kind, and the boundaries they lie across."""
    kinds = {}
    for c in found.curves:
        kinds[c.label] = kinds.get(c.label, 0) + 1
    summary = ", ".join(f"{k} ×{v}" for k, v in sorted(kinds.items())) or "none"
    rest = ", ".join(f"{k} ×{v}" for k, v in found.reason_counts().items())
    typer.echo(f"{len(found.curves)} curves ({summary}) from {len(found.seeds)} seeds in "
               f"{elapsed:.1f} s; {int(found.crossed.sum())} of {found.crossed.size} "
               f"boundaries between cells lie across a curve" + (f" (the others: {rest})"
                                                                  if rest else "")
               + f"; wrote them into {path}")


@app.command(short_help="Maps, sweeps and trajectories from a spec file.")
@with_options(ARCH_OPTION)
def batch(
    spec: Path = typer.Argument(..., metavar="SPEC", help="A batch spec (TOML): jobs of kind map, sweep or "
                                "trajectory; see examples/batch.toml."),
    resume: bool = typer.Option(False, "--resume", help="Complete the outputs of an "
                                "interrupted run: only missing tiles are computed."),
    workers: int | None = typer.Option(None, "--workers", parser=whole, help="Run the tiles "
                                       "on N local Dask worker processes."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Run the tiles on the "
                                         "Dask cluster at this address, e.g. "
                                         "tcp://host:8786."),
    max_memory: float | None = MAX_MEMORY,
    opts=None,
) -> None:
    """Many maps, sweeps and trajectories from one spec file, into crash-safe, resumable
    HDF5 files with provenance; locally or on a Dask cluster."""
    from taichi_gear.jobs.batch import run_spec

    lines = guarded(lambda: run_spec(spec, resume=resume, workers=workers, scheduler=scheduler,
                                     arch=opts.arch.value, max_memory_gib=max_memory),
                    "finished tiles are kept; run again with --resume")
    for line in lines:
        typer.echo(line)


@app.command(short_help="Mesh parameters from gear geometry.")
def tables(
    preset: GearPreset | None = typer.Option(
        None, help="Preset gear pair (paper: the gear pair of the paper's Table 1, torque "
        "calibrated to Ds = 0.89, Dd = 0.79) [default: paper, unless --gear is given]."),
    gear: Path | None = typer.Option(None, "--gear", help="A gear-pair TOML file instead of "
                                     "the preset (fields: docs/MESH.md, example: "
                                     "examples/paper_gear.toml)."),
    reference: StiffnessReference | None = typer.Option(
        None, "--reference", help="Reference stiffness k_av: mean elastic (so thermal and "
        "oil-film compliance bring k below 1) or mean comprehensive (mean k = 1) [default: "
        "elastic, or the gear file's stiffness_reference]."),
    out: Path | None = typer.Option(None, "--out", help="Write the tables to this HDF5 file."),
    plot: Path | None = PLOT,
    overwrite: bool = OVERWRITE,
) -> None:
    """Mesh parameters from gear geometry: print the derived geometry, stiffness and
    backlash; write the dimensionless tables and plot them."""
    from taichi_gear.mesh.files import mesh_tables_job

    lines = guarded(lambda: mesh_tables_job(
        preset.value if preset else None, gear, reference.value if reference else None,
        out=out, plot=plot, overwrite=overwrite))
    for line in lines:
        typer.echo(line)


@app.command("bifurcations", short_help="The located bifurcations of a sweep file.")
def bifurcations_table(
    path: Path = typer.Argument(..., metavar="FILE", help="A sweep file."),
) -> None:
    """Print the table of the bifurcations a sweep located (label, parameter, mechanism,
    codes before and after)."""
    from taichi_gear.analysis.bifurcations import table
    from taichi_gear.jobs.results import read_sweep

    result = guarded(lambda: read_sweep(path))
    typer.echo(table(result.bifurcations, result.param))


@app.command(short_help="Draw the figure of a file again.")
def plot(
    path: Path = typer.Argument(..., metavar="FILE",
                                help="A trajectory, sweep, map or tables file."),
    out: Path | None = typer.Option(None, "--out", help="Figure file [default: the input "
                                    "with .png]."),
    show: str = typer.Option("figure", "--show", help="figure: the file's figure; periods: "
                             "a map's mesh periods run per point (where its dynamics is "
                             "slow)."),
) -> None:
    """Draw the figure of a trajectory, sweep, map, basins or tables file."""
    from taichi_gear.jobs.results import replot

    target = guarded(lambda: replot(path, out, show))
    typer.echo(f"wrote {target}")


@app.command(short_help="A local web page to browse a map or sweep and inspect its points.")
def explore(
    path: Path = typer.Argument(..., metavar="FILE", help="A map or sweep file."),
    port: int | None = typer.Option(None, "--port", min=1, max=65535,
                                    help="Port to listen on [default: a free one]."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on; anything "
                             "but this machine's loopback opens the page to the network."),
    browser: bool = typer.Option(True, "--browser/--no-browser",
                                 help="Open the page in the browser."),
) -> None:
    """Serve a page of the file's maps (or its diagram): hover for a point's values, click for
    its trajectory, attractors and basin, or sweep along a row or column. Ctrl-C stops it."""
    from taichi_gear.explore import serve  # Ctrl-C here: main's Abort, exit 0 too

    guarded(lambda: serve(path, host=host, port=port, open_browser=browser, announce=lambda url:
                          typer.echo(f"explorer of {path} at {url} (Ctrl-C to stop)"),
                          stop_requested=lambda: bool(INTERRUPTED)))


@app.command(short_help="Throughput of the engine.")
@with_options(ARCH_OPTION)
def bench(
    size: int = typer.Option(64, "--size", parser=whole, help="Map of size × size points."),
    max_memory: float | None = MAX_MEMORY,
    opts=None,
) -> None:
    """Throughput of the engine on the benchmark workload, with and without Lyapunov."""
    from taichi_gear.jobs.benchmark import report, throughput

    def work():
        if size < 1:
            fail(f"size must be >= 1, got {size!r}")
        from taichi_gear.engine.runtime import current_arch

        return throughput(size, opts.arch.value, max_memory), current_arch()

    rows, used = guarded(work)
    typer.echo(report(rows, size, used))


def usage_message(err) -> str:
    """click's message of a usage error, in the words of the other errors: an unknown
    option with a suggestion only when one is close, a bad choice with the choices."""
    import difflib
    import re

    if type(err).__name__ == "NoSuchOption":
        close = difflib.get_close_matches(err.option_name, sorted(err.possibilities or ()),
                                          n=1, cutoff=0.75)
        hint = f"did you mean {close[0]}?" if close else "--help lists the options"
        return f"no such option: {err.option_name} ({hint})"
    message = err.format_message().replace("Value error, ", "")
    message = re.sub(r"^Invalid value for '([^']+)'", r"invalid value for \1", message)
    message = re.sub(r"^Missing option '([^']+)'", r"missing option \1", message)
    return message.rstrip(".")


def _stop_on_sigterm(signum, frame):
    """SIGTERM stops a long run like Ctrl-C: finished tiles are kept and the file closed."""
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Console entry point: usage errors become one ``error:`` line and exit code 2."""
    import signal
    import warnings

    from taichi_gear.planning import NumericsWarning

    signal.signal(signal.SIGTERM, _stop_on_sigterm)
    show_other = warnings.showwarning
    shown = set()

    def show(message, category, *args, **kwargs):
        if issubclass(category, NumericsWarning):  # one line, like the errors, and once
            if str(message) not in shown:  # (a batch checks its jobs, then runs them)
                shown.add(str(message))
                typer.echo(f"warning: {message}", err=True)
        else:
            show_other(message, category, *args, **kwargs)

    warnings.showwarning = show
    try:
        code = app(args=argv, prog_name="taichi-gear", standalone_mode=False)
    except typer.Abort:
        typer.echo("error: interrupted", err=True)
        return EXIT_INTERRUPTED
    except USAGE_ERROR as err:
        if type(err).__name__ == "NoArgsIsHelpError":  # bare `taichi-gear`: show the help
            typer.echo(err.format_message())
            return 0
        typer.echo(f"error: {usage_message(err)}", err=True)
        return EXIT_BAD_INPUT
    if code == EXIT_INTERRUPTED and is_explore(sys.argv[1:] if argv is None else argv):
        typer.echo("the explorer stopped", err=True)  # Ctrl-C: how the explorer stops
        return 0
    return code if isinstance(code, int) else 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
