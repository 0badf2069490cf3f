"""Status flags of the kernel: divergence, full section buffers, determinism."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from kernel_runs import run

from taichi_gear.conventions import KIND_DIVERGED, STATUS_DIVERGED, STATUS_HIT_OVERFLOW


def test_diverged_point_is_flagged_has_no_period_and_no_tle():
    """A real blow-up: the traditional model without damping, forced at resonance
    (ω = 1, ε = 1), grows from x0 = 1 past |x| = 50 within a few dozen periods."""
    raw, cls, _ = run([1.0, 1.0], 0.1, 1.0, model_kw={"model": "traditional", "zeta": 0.0},
                      divergence_limit=50.0, transient=0, record=600)
    assert np.all(raw.status & STATUS_DIVERGED)
    assert np.all(cls.kind == KIND_DIVERGED) and list(cls.code) == ["diverged"] * 2
    assert np.all(np.isnan(cls.tle))
    x = raw.strobe[0, :, 0]
    finite = np.isfinite(x)
    first_nan = int(np.argmin(finite))
    assert 5 < first_nan < 600 and not finite[first_nan:].any()  # grew, then stopped
    assert np.abs(x[first_nan - 3:first_nan]).max() > 5 * np.abs(x[:3]).max()


def test_full_section_buffer_keeps_counts_exact_and_sets_a_flag():
    small, cls_small, _ = run(0.6, 0.1, 0.25, max_hits=5)
    big, cls_big, _ = run(0.6, 0.1, 0.25)
    assert small.status[0] & STATUS_HIT_OVERFLOW and not big.status[0] & STATUS_HIT_OVERFLOW
    np.testing.assert_array_equal(small.n_hits, big.n_hits)
    np.testing.assert_array_equal(small.counts, big.counts)
    assert cls_small.code[0] == cls_big.code[0]
    np.testing.assert_array_equal(small.hit_v[0, :, :5], big.hit_v[0, :, :5])


EVENT_LIMIT_RUN = """
import sys
import taichi_gear.engine.events as events
events.MAX_EVENTS_PER_STEP = int(sys.argv[1])  # read when the kernel is compiled
from taichi_gear_cli.main import main
sys.exit(main(["trajectory", "--omega", "2.2", "--F", "0.1", "--eps", "0.25",
               "--integrator", "rk4", "--steps-per-period", "8", "--transient", "100",
               "--record", "64", "--out", sys.argv[2]]))
"""


@pytest.mark.parametrize("limit, flagged", [(1, True), (8, False)])
def test_a_step_with_more_events_than_the_limit_is_flagged_in_the_output(tmp_path, limit,
                                                                         flagged):
    """At 8 steps a period the 1-1-0-1-0 orbit at ω = 2.2 enters and leaves contact within
    one step of T/8: with one event allowed a step the search stops short and the point
    says so (bit STATUS_EVENT_LIMIT, in the printed line and the file); with the shipped
    limit of 8 the same run is not flagged. The limit is a module constant compiled into
    the kernel, so each case runs in its own process."""
    import h5py

    from taichi_gear.conventions import STATUS_EVENT_LIMIT, STATUS_MEANINGS

    out = tmp_path / "t.h5"
    proc = subprocess.run([sys.executable, "-c", EVENT_LIMIT_RUN, str(limit), str(out)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    assert ("[event_limit_reached]" in proc.stdout) == flagged, proc.stdout
    with h5py.File(out, "r") as f:
        status = int(f.attrs["status"])
        assert bool(status & STATUS_EVENT_LIMIT) == flagged
        assert ("event_limit_reached" in str(f.attrs["status_text"])) == flagged
    assert STATUS_MEANINGS[STATUS_EVENT_LIMIT.bit_length() - 1] == "event_limit_reached"


@pytest.mark.parametrize("integrator, grids", [("rk4", 3), ("exact", 1)])
def test_points_are_independent_of_their_neighbours_in_a_batch(integrator, grids):
    """One thread per point: a point's result does not depend on what else runs with it
    (with RK4 the points run on three different automatic step counts)."""
    omegas = np.array([0.2, 0.5, 1.0, 0.3, 3.0])
    batch, _, _ = run(omegas, 0.1, 0.25, integrator=integrator)
    assert len(set(batch.steps_per_period)) == grids
    for i, w in enumerate(omegas):
        alone, _, _ = run(w, 0.1, 0.25, integrator=integrator)
        np.testing.assert_array_equal(batch.strobe[i], alone.strobe[0])
        assert batch.tle[i] == alone.tle[0]


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_an_interrupt_while_the_argument_pack_is_built_is_raised_once_it_is_built():
    # Taichi 1.7.4's ArgPack, interrupted inside its constructor, prints a traceback from
    # its __del__; launch holds Ctrl-C back while it builds the pack
    from taichi_gear.engine import launch

    # a shell without job control starts background jobs (a CI run among them) with
    # SIGINT ignored, and Python then keeps it ignored: Ctrl-C's own handler, for the test
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        built = []
        with pytest.raises(KeyboardInterrupt), launch._interrupts_held():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler runs here: without the hold, KeyboardInterrupt
            built.append(True)
        assert built == [True]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, inherited)
