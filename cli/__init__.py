"""The ``taichi-gear`` command line (installed as the package ``taichi_gear_cli``).

The console script is :func:`run`, so that Ctrl-C while the command line still loads (its
imports take a few tenths of a second) is a quiet exit as it is afterwards."""

import sys


def is_explore(argv: list[str]) -> bool:
    """Whether the command line runs ``explore``, whose normal end is Ctrl-C (exit 0)."""
    words = [a for a in argv if not a.startswith("-")]
    return bool(words) and words[0] == "explore"


#: Set by a Ctrl-C of ``explore`` before its server takes the signal over (a
#: KeyboardInterrupt inside some of Python's own callbacks is dropped).
INTERRUPTED: list = []


def _interrupted(signum, frame):
    INTERRUPTED.append(signum)
    raise KeyboardInterrupt


def run() -> int:
    """The console script: :func:`taichi_gear_cli.main.main`."""
    if is_explore(sys.argv[1:]):
        import signal

        signal.signal(signal.SIGINT, _interrupted)
    try:
        from .main import main

        return main()
    except KeyboardInterrupt:  # before a command's own handling of it
        if is_explore(sys.argv[1:]):
            sys.stderr.write("the explorer stopped\n")
            return 0
        sys.stderr.write("\ninterrupted: nothing was written\n")
        return 130
