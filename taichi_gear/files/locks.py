"""One writer per output: a lock beside each file that a run writes.

A run that writes ``out`` first holds the lock of ``out``: an advisory ``flock`` on the
hidden file ``.<name>.lock`` in the same folder, which names the process holding it. A
second run that wants the same output is refused at once, with one line naming the first
one, instead of computing the same tiles and then losing one of the two results (two maps
at one ``--out``), or breaking the other's file (a batch and its ``--resume``).

The operating system drops the lock when its process ends, however it ends (SIGKILL
included), so a lock never outlives its run; the lock file itself is removed when the run
lets go of it, and one left by a killed run is taken over and removed by the next.
Claims are counted per process: a job that holds its output while its writer holds it too
lets go when both are done. Where ``fcntl`` does not exist (Windows), nothing is locked.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import inspect
import os
import sys
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - not on the platforms CI runs
    fcntl = None

from taichi_gear.errors import OutputError

#: The description of this process that a refused run reads (at most this many characters).
HOLDER_CHARS = 200

#: {output path: [lock file descriptor, claims]} of this process.
_HELD: dict[Path, list] = {}


class OutputBusy(OutputError):
    """The output is being written by another run; the message names it."""


def lock_path(path: str | os.PathLike) -> Path:
    """The lock file of the output ``path``."""
    path = _key(path)
    return path.parent / f".{path.name}.lock"


def claim(path: str | os.PathLike) -> None:
    """Hold the lock of the output ``path`` for this process (once more, if it holds it
    already); raise OutputBusy, naming the other process, if another run holds it."""
    key = _key(path)
    if fcntl is None:
        return
    if key in _HELD:
        _HELD[key][1] += 1
        return
    lock = lock_path(key)
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:
            return  # a folder we cannot write: the output's own check says so
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(fd)
            os.close(fd)
            raise OutputBusy(f"{str(path)!r} is being written by another run "
                             f"({holder or 'a process of this machine'}): not started; "
                             "wait for it to end, or choose another --out") from None
        if _same_file(fd, lock):  # not a lock file its last holder removed meanwhile
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.write(fd, _this_process().encode(errors="replace"))
    _HELD[key] = [fd, 1]


def release(path: str | os.PathLike) -> None:
    """Let go of one claim of ``path``; the last one removes the lock file and unlocks."""
    key = _key(path)
    held = _HELD.get(key)
    if held is None:
        return
    held[1] -= 1
    if held[1] > 0:
        return
    del _HELD[key]
    with contextlib.suppress(OSError):
        os.unlink(lock_path(key))
    os.close(held[0])


@contextlib.contextmanager
def holding(*paths):
    """Hold the locks of ``paths`` (None entries skipped) for the block; all or none. A
    failed write in the block (a full disk: an OSError that names no file, or says the
    device is full) becomes an OutputError naming the output."""
    taken = []
    try:
        for path in paths:
            if path is not None:
                claim(path)
                taken.append(path)
        yield
    except OSError as err:
        if isinstance(err, OutputError) or not taken or not _a_failed_write(err):
            raise
        raise OutputError(f"cannot write {str(taken[0])!r}: {_write_problem(err)}; "
                          "nothing was written to it") from None
    finally:
        for path in reversed(taken):
            release(path)


#: errno values of a write that the device refused.
WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO)


def _a_failed_write(err: OSError) -> bool:
    return err.errno in WRITE_ERRNOS or (err.filename is None and err.errno is None)


def _write_problem(err: OSError) -> str:
    """A failed write in plain words (HDF5's messages name buffers and addresses)."""
    text = str(err)
    for number in WRITE_ERRNOS:
        if err.errno == number or f"errno = {number}," in text:
            return os.strerror(number).lower()
    return err.strerror or text


def writes(parameter: str = "out"):
    """Decorate a job that writes the file given as its argument ``parameter``: the call
    holds that output's lock from its start (before any check or work) to its end."""

    def decorate(function):
        signature = inspect.signature(function)

        @functools.wraps(function)
        def locked_call(*args, **kwargs):
            target = signature.bind(*args, **kwargs).arguments.get(parameter)
            with holding(target):
                return function(*args, **kwargs)

        return locked_call

    return decorate


def _key(path) -> Path:
    """One name per output: the absolute path with its folder's links resolved."""
    path = Path(path)
    return Path(os.path.realpath(path.parent if str(path.parent) else ".")) / path.name


def _same_file(fd: int, path: Path) -> bool:
    try:
        return os.fstat(fd).st_ino == os.stat(path).st_ino
    except FileNotFoundError:
        return False


def _read_holder(fd: int) -> str:
    with contextlib.suppress(OSError):
        return os.pread(fd, HOLDER_CHARS, 0).decode(errors="replace").strip()
    return ""


def _this_process() -> str:
    command = " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv else "python"
    if len(command) > HOLDER_CHARS - 20:
        command = command[:HOLDER_CHARS - 21] + "…"
    return f"pid {os.getpid()}: {command}"
