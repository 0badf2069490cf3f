"""The kernel's lane blocks change no bit: a map run with L points per thread gives the
arrays of the same map run one point per thread (L = 1, the GPU form), on both presets and
both Lyapunov settings, with a point count that is not a multiple of L; and reading a
piecewise-constant table once per step (the ``constant_tables`` specialisation) gives the
arrays of the general table reads."""

import numpy as np
import pytest

from taichi_gear.engine import launch
from taichi_gear.engine.contract import KERNEL_BUFFERS
from taichi_gear.engine.launch import RawRun, point_array
from taichi_gear.engine.runtime import ensure_taichi
from taichi_gear.mesh.presets import mesh_tables
from taichi_gear.params import ModelParams, Numerics

#: 13 × 7 = 91 points: eleven full blocks of 8 and a padded one
OMEGA, LOAD = np.meshgrid(np.linspace(0.3, 2.4, 13), np.linspace(0.03, 0.2, 7))
STEPS = 128


def _run(preset, lyapunov, lanes, max_hits, diagnostics=False):
    ensure_taichi("cpu")
    params = ModelParams(omega=0.3, F=0.1, eps=0.25, preset=preset)
    numerics = Numerics(transient=40, record=64, lyapunov=lyapunov, steps_per_period=STEPS,
                        integrator="rk4")
    points = point_array(OMEGA.ravel(), LOAD.ravel(), 0.25, 1.0, 0.0)
    return launch.run_points(points, params, numerics, max_hits=max_hits,
                             diagnostics=diagnostics, lanes=lanes)


def _assert_same(a: RawRun, b: RawRun):
    for buffer in KERNEL_BUFFERS:
        np.testing.assert_array_equal(getattr(a, buffer.name), getattr(b, buffer.name),
                                      err_msg=buffer.name)


@pytest.mark.parametrize("preset", ["piecewise", "paper"])
@pytest.mark.parametrize("lyapunov", [False, True])
def test_lane_blocks_give_the_bits_of_one_point_per_thread(preset, lyapunov):
    from taichi_gear.engine.lanes import CPU_LANES

    for max_hits in (0, 16):  # crossings only counted (maps), or located and kept
        one = _run(preset, lyapunov, 1, max_hits)
        blocked = _run(preset, lyapunov, CPU_LANES, max_hits)
        _assert_same(one, blocked)
        assert np.isfinite(one.strobe).all()
        assert (one.counts.sum(axis=1) > 0).any(), "the map should contain impacting orbits"


def test_constant_table_reads_give_the_bits_of_the_general_reads(monkeypatch):
    from taichi_gear.engine.lanes import CPU_LANES

    special = _run("piecewise", True, CPU_LANES, 16, diagnostics=True)
    monkeypatch.setattr(launch, "constant_within_steps", lambda grid: False)
    general = _run("piecewise", True, CPU_LANES, 16, diagnostics=True)
    _assert_same(special, general)


def test_piecewise_tables_are_constant_within_steps_and_paper_tables_are_not():
    from taichi_gear.mesh.tables import build_step_grid

    for preset, expected in (("piecewise", True), ("paper", False)):
        grid = build_step_grid(mesh_tables(ModelParams(omega=1.0, F=0.1, eps=0.25, preset=preset)), STEPS)
        assert launch.constant_within_steps(grid) is expected


def test_a_request_for_another_arch_than_the_one_running_is_refused():
    from taichi_gear.engine.lanes import CPU_LANES, lanes_for
    from taichi_gear.engine.runtime import BackendError, current_arch

    running = ensure_taichi("cpu")
    assert ensure_taichi("auto") == running == current_arch()
    with pytest.raises(BackendError, match=f"'cuda' requested.*already running on '{running}'"):
        ensure_taichi("cuda")
    assert lanes_for(running) == (CPU_LANES, 512)
    assert lanes_for("cuda") == (1, 1)  # one point a thread on a GPU


@pytest.mark.parametrize("integrator", ["rk4", "exact"])
def test_a_block_mixing_diverged_and_nan_lanes_with_live_ones_gives_the_bits_of_one_point_per_thread(
        integrator):
    """Lanes that stop early (diverged past a low divergence limit, or started from NaN)
    share blocks with lanes that run on: each lane's records are its own run's."""
    from taichi_gear.conventions import STATUS_DIVERGED
    from taichi_gear.engine.lanes import CPU_LANES

    ensure_taichi("cpu")
    params = ModelParams(omega=1.0, F=0.13, eps=0.25)
    numerics = Numerics(transient=20, record=64, steps_per_period=STEPS, integrator=integrator,
                        divergence_limit=1.6)
    omega = np.linspace(0.5, 2.0, 27)
    x0 = np.where(np.arange(27) % 9 == 4, np.nan, 1.0)
    points = point_array(omega, 0.13, 0.25, x0, 0.0)
    one, blocked = (launch.run_points(points, params, numerics, max_hits=16, lanes=lanes,
                                      diagnostics=True) for lanes in (1, CPU_LANES))
    _assert_same(one, blocked)
    diverged = (one.status & STATUS_DIVERGED) != 0
    assert diverged[np.isnan(x0)].all()
    assert 0 < diverged[~np.isnan(x0)].sum() < (~np.isnan(x0)).sum()  # some, not all


def test_taichi_looks_up_each_function_s_source_once_a_process():
    """runtime._remembered_sources: Taichi 1.7 inlines a ti.func at every call and looks
    its source up each time; the first answer is kept, and it is inspect's."""
    import inspect

    import taichi as ti
    from taichi.lang import kernel_impl

    from taichi_gear.engine import closed_form
    from taichi_gear.engine.runtime import ensure_taichi

    ensure_taichi()
    if tuple(ti.__version__[:2]) != (1, 7):
        pytest.skip("written against the Taichi 1.7 series")
    func = closed_form.hull.func.func  # the Python function of the ti.func
    assert kernel_impl.getsourcelines(func) == inspect.getsourcelines(func)
    hits = kernel_impl.getsourcelines.cache_info().hits
    kernel_impl.getsourcelines(func)
    assert kernel_impl.getsourcelines.cache_info().hits == hits + 1
