"""Each job's own options are declared once (taichi_gear.jobs.options): the command line,
the batch spec and the library take their names, defaults and checks from the
declarations, so a bad value reads the same wherever it is given."""

import pytest
import typer

from cli.main import app, main
from taichi_gear.axes import Axis
from taichi_gear.jobs.batch_spec import KIND_KEYS, SpecError, load_spec
from taichi_gear.jobs.options import (
    BATCH_JOBS,
    MAP,
    ORBIT,
    REQUIRED,
    SWEEP,
    TRAJECTORY,
    JobOptions,
    Option,
)
from taichi_gear.jobs.sweep import sweep
from taichi_gear.params import ParameterError

COMMANDS = {"trajectory": TRAJECTORY, "orbit": ORBIT, "sweep": SWEEP, "map": MAP}


def _command_options(name: str) -> dict:
    command = typer.main.get_command(app).commands[name]
    return {p.name: p for p in command.params if p.param_type_name == "option"}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_declared_option_is_an_option_of_its_command_with_the_declared_default(command):
    options = _command_options(command)
    for declared in COMMANDS[command]:
        given = options[declared.name]
        assert declared.cli_flag.split("/")[0] in given.opts
        assert given.required == declared.required
        if not declared.required and declared.default is not None:
            default = given.default.value if hasattr(given.default, "value") else given.default
            assert declared.check(default) == declared.default, declared.name


def test_the_batch_keys_of_each_kind_are_its_declared_options():
    for kind, job in BATCH_JOBS.items():
        assert KIND_KEYS[kind] == set(job.names)


SWEEP_SPEC = """[[job]]
kind = "sweep"
out = "{out}"
param = "omega"
start = 1.0
stop = 1.2
num = 3
transient = 200
record = 64
{extra}
"""


def test_a_batch_sweep_gets_the_declared_defaults_and_takes_every_declared_key(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SWEEP_SPEC.format(out=tmp_path / "s.h5", extra=""))
    (job,) = load_spec(spec)
    for option in SWEEP:
        if option.library:
            assert job.options[option.name] == option.default, option.name
    spec.write_text(SWEEP_SPEC.format(out=tmp_path / "s.h5",
                                      extra="max_hits = 64\nbifurcation_tol = 1e-7"))
    (job,) = load_spec(spec)
    assert job.options["max_hits"] == 64 and job.options["bifurcation_tol"] == 1e-7
    assert job.numerics.max_hits != 64  # the sweep's own key, not the Numerics field


def test_a_bad_value_reads_the_same_from_the_command_line_the_batch_and_the_library(
        tmp_path, capsys):
    message = "max_hits must be >= 1, got 0"
    code = main(["sweep", "--param", "omega", "--start", "1", "--stop", "1.2", "--num", "3",
                 "--max-hits", "0", "--out", str(tmp_path / "c.h5")])
    assert code == 2 and message in capsys.readouterr().err
    spec = tmp_path / "s.toml"
    spec.write_text(SWEEP_SPEC.format(out=tmp_path / "s.h5", extra="max_hits = 0"))
    with pytest.raises(SpecError, match=f"key 'max_hits': {message}"):
        load_spec(spec)
    with pytest.raises(ParameterError, match=message):  # before any work: no kernel runs
        sweep(Axis("omega", 1.0, 1.2, 3), max_hits=0)
    assert not (tmp_path / "c.h5").exists() and not (tmp_path / "s.h5").exists()


def test_a_library_function_whose_default_differs_from_the_declaration_is_refused():
    job = JobOptions("toy", (Option("width", int, 3, "A width.", minimum=1),))

    def agrees(*, width=3):
        return width

    def differs(*, width=4):
        return width

    checked = job.takes(agrees)
    assert checked() == 3 and checked(width=5) == 5
    with pytest.raises(ParameterError, match="width must be >= 1, got 0"):
        checked(width=0)
    with pytest.raises(TypeError, match="default of 'width' is 4, declared 3"):
        job.takes(differs)


def test_an_option_converts_what_a_spec_or_command_line_writes_and_names_a_bad_value():
    box = MAP["ics_box"]
    assert box.check("-1:1:-2:2") == (-1.0, 1.0, -2.0, 2.0) == box.check([-1, 1, -2, 2])
    with pytest.raises(ParameterError, match="ics_box must be 4 numbers xmin:xmax:vmin:vmax, "
                                             "got '1:2'"):
        box.check("1:2")
    assert SWEEP["start"].check(1) == 1.0 and isinstance(SWEEP["start"].check(1), float)
    with pytest.raises(ParameterError, match="follow must be true or false, got 1"):
        SWEEP["follow"].check(1)
    with pytest.raises(ParameterError, match="direction must be one of up, down, got 'left'"):
        SWEEP["direction"].check("left")
    with pytest.raises(ParameterError, match="param missing"):
        SWEEP.checked({"start": 1.0})
    assert SWEEP["param"].default is REQUIRED


def test_every_option_of_a_command_is_a_key_of_its_batch_job():
    """But those of the run as a whole, which `taichi-gear batch` takes itself (--arch,
    --max-memory, --resume), and --overwrite: a batch replaces no file (its --resume
    completes its own)."""
    import typer.main

    from cli.main import app
    from taichi_gear.jobs import batch_spec

    run_level = {"arch", "max_memory", "resume", "overwrite"}
    commands = typer.main.get_command(app).commands
    for kind in ("map", "sweep", "trajectory"):
        keys = (batch_spec.COMMON_KEYS | batch_spec.MODEL_KEYS | batch_spec.NUMERICS_KEYS
                | batch_spec.KIND_KEYS[kind])
        options = {p.name for p in commands[kind].params}
        assert options - keys - run_level == set(), kind


def test_the_help_cites_no_file_a_pip_user_lacks_and_says_the_parameters_are_dimensionless():
    """An installed package has no docs/ folder: the help names what it means instead."""
    import typer.main

    from cli.main import app

    commands = typer.main.get_command(app).commands
    for name, command in commands.items():
        for p in command.params:
            assert "MODEL.md" not in (getattr(p, "help", None) or ""), (name, p.name)
    helps = {p.name: p.help for p in commands["trajectory"].params}
    for name in ("omega", "F", "eps", "Ds", "Dd", "zeta"):
        assert "dimensionless" in helps[name], name
    assert "natural frequency" in helps["omega"]
