"""Work refused before it starts: too large for memory, a mesh too slow for the step
ladder, outputs of the wrong kind or suffix (one `error:` line, exit 2, no file).

(From the new-user review: each defect pinned by the behaviour that fixes it.)"""

import re
import time

import pytest
from cli_helpers import SHORT, one_error, run_cli

# ---------------------------------------------------------------- 1. memory and disk


def test_a_map_larger_than_memory_is_refused_at_once_with_its_estimate(tmp_path, capsys):
    out = tmp_path / "huge.h5"
    started = time.monotonic()
    code, stdout, err = run_cli(["map", "--x", "omega:0.2:2:100000", "--y", "F:0.02:0.2:100000",
                                 "--out", str(out)], capsys)
    one_error(code, stdout, err, "10", "GiB of memory", "--max-memory")
    # 1e10 cells × 189 bytes of the map file's datasets (FILES.md): code, n, p, q, r, s
    # (int16: 12), kind, status, n_attractors, visits, settled (int8: 5), periods_run
    # (int32: 4), tle, zero_one, x_end, v_end (float64: 32), the strobe box (4 float32: 16),
    # floquet/re, floquet/im (2 × 2 float64: 32), and the engineering values fm_max,
    # fm_min, dynamic_factor, impact_speed, impact_rate, dte_rms and the five states'
    # shares (11 float64: 88), in GiB (printed with a thousands separator)
    estimate = float(re.search(r"about ([\d,.]+) GiB", err).group(1).replace(",", ""))
    assert abs(estimate - 1e10 * 189 / 2**30) <= 0.01 * estimate
    assert time.monotonic() - started < 5 and not out.exists()


def test_max_memory_sets_the_limit_that_a_small_map_is_checked_against(tmp_path, capsys):
    code, stdout, err = run_cli(["map", "--x", "omega:0.5:2:4", "--y", "F:0.05:0.2:3",
                                 "--out", str(tmp_path / "m.h5"), "--max-memory", "1e-6"]
                                + SHORT, capsys)
    one_error(code, stdout, err, "the --max-memory limit")
    code, _, _ = run_cli(["map", "--x", "omega:0.5:2:4", "--y", "F:0.05:0.2:3",
                          "--out", str(tmp_path / "m.h5"), "--max-memory", "1"] + SHORT, capsys)
    assert code == 0 and (tmp_path / "m.h5").exists()


def test_the_map_estimate_counts_every_dataset_of_the_map_file():
    import numpy as np

    from taichi_gear.files.schema import map_fields
    from taichi_gear.params import Numerics
    from taichi_gear.planning import TILE_MEMORY_BYTES, map_needs

    # independent count: kind 1, code 2, n p q r s 5×2, tle 8, zero_one 8, status 1,
    # n_attractors 1, x_end and v_end 2×8, the strobe box 4×4, visits 1, periods_run 4,
    # settled 1, the two Floquet multipliers' real and imaginary parts 2×2×8, and the
    # engineering values: fm_max, fm_min, dynamic_factor, impact_speed, impact_rate,
    # dte_rms 6×8 and the five states' shares 5×8
    # On disk the file twice (being written, and its final copy while it is finished),
    # and the fixed-length code table of 32-byte entries: a code a cell, and one per
    # initial condition with K > 1.
    memory, disk = map_needs(1000, 1, Numerics())
    per_cell = 47 + 16 + 1 + 4 + 1 + 32 + 88
    assert disk == 2 * 1000 * per_cell + 32 * 1000
    assert 1000 * per_cell < memory <= 1000 * per_cell + TILE_MEMORY_BYTES  # and one tile
    # with K initial conditions, ic_code (int16) per initial condition on top
    _, disk4 = map_needs(1000, 4, Numerics())
    assert disk4 == 2 * 1000 * (189 + 2 * 4) + 32 * 1000 * 5
    assert sum(np.dtype(f.dtype).itemsize for f in map_fields(1)) == 47 + 2 * 8 + 4 * 4 + 1 + 5 + 88


def test_a_batch_spec_with_a_map_larger_than_memory_is_refused(tmp_path, capsys):
    spec = tmp_path / "big.toml"
    spec.write_text('[[job]]\nname = "huge"\nkind = "map"\nout = "huge.h5"\n'
                    'x = "omega:0.2:2:100000"\ny = "F:0.02:0.2:100000"\n')
    code, stdout, err = run_cli(["batch", str(spec)], capsys)
    one_error(code, stdout, err, "job 1", "GiB of memory")
    assert not (tmp_path / "huge.h5").exists()


# ---------------------------------------------------------------- 3. tiny ω


@pytest.mark.parametrize("args", [
    ["trajectory", "--omega", "1e-6", "--F", "0.1", "--eps", "0.25"],
    ["map", "--x", "omega:1e-4:1:4", "--y", "F:0.05:0.2:3"],
])
def test_a_mesh_too_slow_for_the_step_ladder_is_refused_with_the_work(args, tmp_path, capsys,
                                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    started = time.monotonic()
    code, stdout, err = run_cli(args, capsys)
    one_error(code, stdout, err, "RK4 steps per mesh period", "steps per point")
    assert time.monotonic() - started < 5
    assert not list(tmp_path.rglob("*.h5"))


# ---------------------------------------------------------------- 4. output suffixes


@pytest.mark.parametrize("extra, words", [
    (["--plot", "sw.h5"], "unknown figure format '.h5'"),
    (["--out", "sw.png"], "the results file must be HDF5"),
])
def test_a_figure_or_results_file_of_the_wrong_kind_is_refused_before_work(
        extra, words, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    started = time.monotonic()
    code, stdout, err = run_cli(["sweep", "--param", "F", "--start", "0.2", "--stop", "0.02",
                                 "--num", "40"] + extra, capsys)
    one_error(code, stdout, err, words)
    assert time.monotonic() - started < 5
    assert not list(tmp_path.rglob("sw.*"))
