"""The ``taichi-gear`` command line (installed as the package ``taichi_gear_cli``).

The console script is :func:`run`, so that Ctrl-C while the command line still loads (its
imports take a few tenths of a second) is a quiet exit as it is afterwards."""

import sys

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
