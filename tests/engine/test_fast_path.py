"""The kernel's fast path (a step keeps its plain RK4 result when neither an event nor a
section crossing can have happened) changes no bit of any output: the same map run with
the full event and section search at every step gives identical arrays."""

import numpy as np
import pytest

from taichi_gear.engine.contract import KERNEL_BUFFERS
from taichi_gear.engine.launch import point_array, run_points
from taichi_gear.engine.runtime import ensure_taichi
from taichi_gear.params import ModelParams, Numerics


@pytest.mark.parametrize("preset", ["piecewise", "paper"])
@pytest.mark.parametrize("lyapunov", [False, True])
def test_fast_path_gives_the_bits_of_the_full_search(preset, lyapunov):
    ensure_taichi("cpu")
    omega, F = np.meshgrid(np.linspace(0.3, 2.4, 12), np.linspace(0.03, 0.2, 6))
    points = point_array(omega.ravel(), F.ravel(), 0.25, 1.0, 0.0)
    params = ModelParams(omega=0.3, F=0.1, eps=0.25, preset=preset)
    numerics = Numerics(transient=60, record=64, lyapunov=lyapunov, integrator="rk4")
    fast, full = (run_points(points, params, numerics, max_hits=64, diagnostics=True,
                             fast_path=fast_path) for fast_path in (True, False))
    for buffer in KERNEL_BUFFERS:
        np.testing.assert_array_equal(getattr(fast, buffer.name), getattr(full, buffer.name),
                                      err_msg=buffer.name)
    assert np.isfinite(fast.strobe).all()
