"""The ``taichi-gear`` command line (installed as the package ``taichi_gear_cli``).

The console script is :func:`run`, so that Ctrl-C while the command line still loads (its
imports take a few tenths of a second) is a quiet exit as it is afterwards."""

import os
import sys

# One BLAS thread: the kernels already use every core, and the host's matrix products (the
# 0-1 test's, a few MB each) are too small to gain from more. With the machine's other work
# on a core, OpenBLAS's second thread waits on it: a 128 x 128 map's 0-1 test took twice as
# long (PERFORMANCE.md). Set before numpy is imported; a caller's own setting is kept.
for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

from .stopping import interrupted, is_explore


def run() -> int:
    """The console script: :func:`taichi_gear_cli.main.main`."""
    if is_explore(sys.argv[1:]):
        import signal

        signal.signal(signal.SIGINT, interrupted)
    try:
        from .main import main

        return main()
    except KeyboardInterrupt:  # before a command's own handling of it
        if is_explore(sys.argv[1:]):
            sys.stderr.write("the explorer stopped\n")
            return 0
        sys.stderr.write("\ninterrupted: nothing was written\n")
        return 130
