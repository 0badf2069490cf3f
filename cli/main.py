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


class Counting(str, Enum):
    sections = "sections"
    events = "events"


class Arch(str, Enum):
    cpu = "cpu"
    auto = "auto"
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
PRESET = typer.Option(Preset.piecewise, help="Mesh-parameter tables (MODEL.md §8).")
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
ARCH = typer.Option(Arch.cpu, help="Taichi backend (auto: CUDA when present, else CPU).")
OUT = typer.Option(None, "--out", help="Write the results to this HDF5 file.")
PLOT = typer.Option(None, "--plot", help="Write the figure to this file (PNG, PDF, SVG).")


def checked_outputs(*paths: Path | None) -> None:
    """Fail before any computation if an output cannot be written."""
    from taichi_gear.io import check_writable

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
    from taichi_gear.io import OutputError
    from taichi_gear.params import ModelParams, Numerics, ParameterError

    try:
        params = ModelParams(omega=omega, F=F, eps=eps, zeta=zeta, Ds=Ds, Dd=Dd,
                             model=model.value, preset=preset.value)
        numerics = Numerics(steps_per_period=steps_per_period, transient=transient,
                            record=record, x0=x0, v0=v0, n_max=n_max, period_tol=period_tol,
                            lyapunov=lyapunov, counting=counting.value)
        checked_outputs(out, plot)
    except (ParameterError, OutputError) as err:
        fail(str(err))
    from taichi_gear.runtime import BackendError, ensure_taichi
    from taichi_gear.single_point import run_trajectory

    try:
        ensure_taichi(arch.value)
    except BackendError as err:
        fail(str(err))
    result = run_trajectory(params, numerics, arch=arch.value)
    try:
        if out is not None:
            result.save(out)
        if plot is not None:
            result.plot(plot)
    except OSError as err:
        fail(str(err))
    typer.echo(result.summary())


def main(argv: list[str] | None = None) -> int:
    """Console entry point: usage errors become one ``error:`` line and exit code 2."""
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
