"""The benchmark's C, Numba and NumPy versions of the kernel's algorithm agree with it
bitwise (same operations in the same order, IEEE float64), which cross-checks both sides.
The C stays bitwise whatever the kernel's refactors; Numba and NumPy may move to a
relative 1e-10 if a change reorders the kernel's operations (docs/PERFORMANCE.md)."""

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository's benchmarks/

from taichi_gear.engine.launch import run_points
from taichi_gear.jobs.benchmark import workload


@pytest.mark.parametrize("name", ["c_engine", "numba_engine", "numpy_engine"])
def test_contender_reproduces_the_kernel_bitwise(name):
    if name == "numba_engine":
        pytest.importorskip("numba")
    module = importlib.import_module(f"benchmarks.contenders.{name}")
    if hasattr(module, "available") and not module.available():
        pytest.skip("no C compiler")
    points, grid, consts, numerics, params = workload(4, 4)
    # few periods: the numpy contender steps in Python, and the bits agree or not from
    # the first events on
    numerics = numerics.replace(transient=6, record=16, n_max=8)
    out = module.run(points, grid, consts, numerics.transient, numerics.record, numerics.n_max,
                     True)
    raw = run_points(points, params, numerics, max_hits=0)
    np.testing.assert_array_equal(out["strobe"], raw.strobe)
    np.testing.assert_array_equal(out["counts"], raw.counts)
    np.testing.assert_array_equal(out["counts_at"], raw.counts_at)
    np.testing.assert_array_equal(out["tle"], raw.tle)
    np.testing.assert_array_equal(out["monodromy"], raw.monodromy)
