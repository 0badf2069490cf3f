"""The README's "From Python" section runs as written (its maps and sweeps made smaller)."""

import re
from pathlib import Path

import matplotlib
from reference_codes import reference_code

matplotlib.use("Agg")

README = Path(__file__).resolve().parents[2] / "README.md"


def python_blocks():
    text = README.read_text()
    section = text.split("## From Python", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.DOTALL)


def test_the_readme_python_examples_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    blocks = python_blocks()
    assert len(blocks) == 2
    namespace = {}
    exec(compile(blocks[0], "README trajectory example", "exec"), namespace)  # noqa: S102
    assert namespace["r"].code == reference_code("omega 0.6, F 0.1") and (tmp_path / "run.png").exists()
    # the same calls on fewer points: 400 → 12 sweep points, 256 × 256 → 6 × 6 map points,
    # 64 × 64 → 6 × 6 initial states
    small = re.sub(r"\b400\b", "12", blocks[1])
    small = re.sub(r"\b(256|64)\b", "6", small)
    exec(compile(small, "README sweep and map example", "exec"), namespace)  # noqa: S102
    assert namespace["s"].values.size == 12 and namespace["m"].codes().shape == (6, 6)
    assert namespace["c"].count >= 1 and namespace["b"].fraction.shape[0] == 3
    assert (tmp_path / "map.h5").exists() and (tmp_path / "b.h5").exists()


def test_the_top_level_names_each_command_s_library_side_without_starting_taichi():
    import subprocess
    import sys

    import taichi_gear as tg
    from taichi_gear.jobs import basin_sweep, map_curves, maps, results, sweep

    assert tg.sweep is sweep.sweep and tg.behaviour_map is maps.behaviour_map
    assert tg.basins is basin_sweep.basin_fractions and tg.curves is map_curves.curves
    assert tg.open is results.load and set(tg.__all__) <= set(dir(tg))
    for name in tg.__all__:
        assert getattr(tg, name) is not None, name
    loaded = subprocess.run([sys.executable, "-c", ("import sys, taichi_gear as tg; "
                             "print('taichi' in sys.modules, 'h5py' in sys.modules)")],
                            capture_output=True, text=True, check=True).stdout.split()
    assert loaded == ["False", "False"]


def test_ci_runs_the_readmes_test_command_and_both_commands_start_with_bootstrap():
    import os

    root = README.parent
    lines = README.read_text().splitlines()
    commands = [lines[i + 1] for i, line in enumerate(lines)
                if line.startswith(("# 1. install", "# 2. run the tests"))]
    assert len(commands) == 2 and all(c.startswith("./bootstrap") for c in commands)
    ci = (root / ".ci" / "run").read_text().strip().splitlines()
    # the README's test command, then only the slow tier (--runslow) after it
    after = ci[ci.index(commands[1]) + 1:]
    assert all(line.startswith("#") or "pytest --runslow" in line for line in after), after
    assert os.access(root / "bootstrap", os.X_OK)
