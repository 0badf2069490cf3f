"""The package's layers stay one-way (pyproject's import-linter contracts) and no module of
taichi_gear or the CLI takes part in an import cycle."""

import shutil
import subprocess

import grimp
import pytest


def test_import_linter_contracts_are_kept():
    import sys
    from pathlib import Path

    beside = Path(sys.executable).parent / "lint-imports"  # a virtual environment's, unactivated
    exe = str(beside) if beside.exists() else shutil.which("lint-imports")
    if exe is None:
        pytest.fail("lint-imports is missing: install the test extra (pip install -e '.[test]')")
    run = subprocess.run([exe], check=False, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]


def _cycle(graph, modules):
    """One import cycle among ``modules`` as a list of names, or None (depth-first search)."""
    colour = dict.fromkeys(modules, 0)  # 0 new, 1 on the stack, 2 done
    stack = []

    def visit(m):
        colour[m] = 1
        stack.append(m)
        for n in sorted(graph.find_modules_directly_imported_by(m)):
            if n not in colour:
                continue
            if colour[n] == 1:
                return stack[stack.index(n):] + [n]
            if colour[n] == 0 and (found := visit(n)):
                return found
        stack.pop()
        colour[m] = 2
        return None

    for m in sorted(modules):
        if colour[m] == 0 and (found := visit(m)):
            return found
    return None


def test_no_import_cycle_in_the_package_or_the_cli():
    graph = grimp.build_graph("taichi_gear", "taichi_gear_cli")
    # a package's __init__ re-exporting its own submodules is not a cycle of layers
    modules = {m for m in graph.modules if m not in ("taichi_gear", "taichi_gear.mesh")}
    assert "taichi_gear.engine.kernel" in modules and "taichi_gear.jobs.maps" in modules
    assert _cycle(graph, modules) is None


def test_the_cycle_finder_finds_a_planted_cycle():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}

    class Planted:
        def find_modules_directly_imported_by(self, m):
            return edges[m]

    assert _cycle(Planted(), {"a", "b", "c", "d"}) == ["a", "b", "c", "a"]


PLAN_WITHOUT_TAICHI = """
import sys
from taichi_gear.axes import Axis
from taichi_gear.jobs.maps import plan_map
from taichi_gear.params import ParameterError
from taichi_gear.planning import check_run
from taichi_gear.params import Numerics

plan = plan_map(Axis("omega", 0.2, 2.0, 64), Axis("F", 0.02, 0.2, 48), arch="cpu")
assert plan.tiles >= 1
try:
    check_run((Axis("omega", 0.2, 2.0, 8),), {}, Numerics(steps_per_period=8, integrator="rk4"))
except ParameterError as err:
    assert "steps_per_period=8" in str(err), err
else:
    raise AssertionError("8 RK4 steps per period at omega = 0.2 was accepted")
# the exact integrator has no step count to refuse
check_run((Axis("omega", 0.2, 2.0, 8),), {}, Numerics(steps_per_period=8, integrator="exact"))
assert "taichi" not in sys.modules, "planning imported Taichi"
print("ok")
"""


def test_planning_a_map_validates_it_without_starting_taichi():
    import sys

    run = subprocess.run([sys.executable, "-c", PLAN_WITHOUT_TAICHI], check=False,
                         capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr[-2000:]


def test_every_computing_command_takes_the_model_and_numerics_defaults_of_params():
    from dataclasses import fields

    import typer

    from taichi_gear.params import ModelParams, Numerics
    from taichi_gear_cli.main import app

    # the model's own preset and switches where none is given: None in both
    declared = {f.name: f.default for f in fields(ModelParams)}
    expected = {**{k: declared[k] for k in ("preset", "model", "zeta", "Ds", "Dd", "backlash",
                                            "backlash_value", "free_damping")},
                **{k: getattr(Numerics(), k) for k in ("transient", "record", "steps_per_period",
                                                        "x0", "v0", "n_max", "period_tol",
                                                        "counting", "lyapunov")}}
    group = typer.main.get_command(app)
    for name in ("trajectory", "sweep", "map"):
        defaults = {p.name: p.default for p in group.commands[name].params}
        for key, value in expected.items():
            got = defaults[key]
            got = getattr(got, "value", got)  # enum options
            assert got == value, (name, key, got, value)
