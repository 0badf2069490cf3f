"""What Ctrl-C means to the command line: for ``explore`` it is how the server stops (exit
0), and one that comes before the server takes the signal over is remembered here."""


def is_explore(argv: list[str]) -> bool:
    """Whether the command line runs ``explore``, whose normal end is Ctrl-C (exit 0)."""
    words = [a for a in argv if not a.startswith("-")]
    return bool(words) and words[0] == "explore"


#: Set by a Ctrl-C of ``explore`` before its server takes the signal over (a
#: KeyboardInterrupt inside some of Python's own callbacks is dropped).
INTERRUPTED: list = []


def interrupted(signum, frame):
    INTERRUPTED.append(signum)
    raise KeyboardInterrupt
