"""HDF5 helpers shared by every results object: atomic writes and parameter attributes.

A file is written to a temporary name in the target folder and renamed into place when
complete, so a failed or interrupted write never leaves a half-written file behind.
"""

from __future__ import annotations

import contextlib
import functools
import os
import tempfile
from pathlib import Path

import numpy as np

from taichi_gear._version import __version__
from taichi_gear.errors import OutputError
from taichi_gear.params import ModelParams, Numerics


def writability_problem(path: str | os.PathLike, folders_made: bool = False) -> str | None:
    """Why ``path`` could not be created, in one line, or None. With ``folders_made`` its
    missing folders will be created first, so the nearest existing one is probed."""
    path = Path(path)
    if path.is_dir():
        return f"cannot write {str(path)!r}: it is a directory"
    if path.exists() and not os.access(path, os.W_OK):
        return f"cannot write {str(path)!r}: it exists and is read-only"
    folder = path.parent if str(path.parent) else Path(".")
    while folders_made and not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.exists():
        return f"cannot write {str(path)!r}: folder {str(folder)!r} does not exist"
    if not folder.is_dir():
        return f"cannot write {str(path)!r}: {str(folder)!r} is not a folder"
    try:  # a real probe: permission bits say nothing for root or on special filesystems
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-", delete=True):
            pass
    except OSError as err:
        return f"cannot write {str(path)!r}: {err.strerror or err}"
    return None


def check_writable(path: str | os.PathLike) -> Path:
    """Fail early, before any computation, if ``path`` cannot be created."""
    problem = writability_problem(path)
    if problem:
        raise OutputError(problem)
    return Path(path)


#: Suffixes of the HDF5 files taichi_gear writes (the map and sweep files are also netCDF).
HDF5_SUFFIXES = (".h5", ".hdf5", ".nc")


@functools.cache
def figure_formats() -> list[str]:
    """The figure formats matplotlib can write here (png, pdf, svg, …)."""
    from matplotlib.figure import Figure

    return sorted(Figure().canvas.get_supported_filetypes())


def check_outputs(out=None, plot=None, kind: str | None = None,
                  overwrite: bool = False) -> None:
    """Before any work: ``out`` (an HDF5 file) and ``plot`` (a figure) can be written, and
    each has the suffix of its kind. An existing ``out`` is replaced only if taichi_gear
    wrote it, and, unless ``overwrite``, only if it is a file of the ``kind`` about to be
    written (a sweep is not lost to an ``orbit --out`` typo). Raises OutputError naming the
    path."""
    for path, hdf5 in ((out, True), (plot, False)):
        if path is None:
            continue
        path = check_writable(path)
        suffix = path.suffix.lower()
        if hdf5 and suffix not in HDF5_SUFFIXES:
            raise OutputError(f"cannot write {str(path)!r}: the results file must be HDF5 "
                              f"({', '.join(HDF5_SUFFIXES)}), got {path.suffix or 'no suffix'!r}")
        existing = file_kind(path) if hdf5 and path.exists() else None  # read once
        if hdf5 and path.exists() and existing is None:
            raise OutputError(f"{str(path)!r} exists and is not a taichi_gear file: not "
                              "overwritten (remove it, or choose another --out)")
        if existing is not None and kind and not overwrite and existing != kind:
            raise OutputError(f"{str(path)!r} is {_a(existing)} file; this run writes "
                              f"{_a(kind)} file: not replaced (give --overwrite to replace "
                              "it, or choose another --out)")
        if not hdf5 and not suffix:
            raise OutputError(f"cannot write {str(path)!r}: a figure needs a suffix that "
                              f"names its format ({', '.join(figure_formats())})")
        if not hdf5 and suffix.lstrip(".") not in figure_formats():
            raise OutputError(f"cannot write {str(path)!r}: unknown figure format "
                              f"{path.suffix!r} (use one of {', '.join(figure_formats())})")


def _a(word: str) -> str:
    return ("an " if word[0] in "aeio" else "a ") + word


#: The ``kind`` attribute of each file that taichi_gear writes (docs/FILES.md).
FILE_KINDS = ("trajectory", "orbit", "sweep", "map", "basins", "tables")


def file_kind(path) -> str | None:
    """The ``kind`` of the taichi_gear file at ``path`` (one of FILE_KINDS), or None where
    there is none, or it is not one of ours: only our files may an output replace."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            kind = f.attrs.get("kind")
    except (OSError, ValueError):
        return None
    if isinstance(kind, bytes):
        kind = kind.decode(errors="replace")
    return kind if isinstance(kind, str) and kind in FILE_KINDS else None


def readable_by_all(path) -> None:
    """Give a temporary file (mkstemp makes them 0600) the permissions of a file created
    normally under the current umask."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def remove_stale_parts(path: Path) -> None:
    """The temporary files (``.<name>.<pid>.*.part``) that a run killed while writing
    ``path`` left: those of a process that is no longer running on this machine."""
    for stale in stale_parts(path):
        with contextlib.suppress(OSError):
            stale.unlink()


def stale_parts(path: Path) -> list[Path]:
    """The temporary files that runs killed while writing ``path`` left, newest first."""
    path = Path(path)
    found = []
    for part in path.parent.glob(f".{path.name}.*.part"):
        pid = part.name[len(path.name) + 2:].split(".", 1)[0]
        if pid.isdigit() and not _running(int(pid)):
            with contextlib.suppress(OSError):
                found.append((part.stat().st_mtime, part))
    return [part for _, part in sorted(found, reverse=True)]


def _running(pid: int) -> bool:
    """Whether process ``pid`` runs here: a zombie (killed, not yet reaped by its parent)
    does not."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as stat:
            return stat.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except (OSError, IndexError):
        return True


class PendingFile:
    """A file written under a temporary name in the target folder (mode 0666 & ~umask,
    like a file created normally), that ``commit`` renames into place and ``discard``
    deletes: the one way every output of taichi_gear appears whole or not at all."""

    def __init__(self, path: str | os.PathLike):
        from .locks import claim

        self.path = check_writable(path)
        claim(self.path)  # one writer per output (files.locks); let go at commit/discard
        self._claimed = True
        try:
            remove_stale_parts(self.path)
            fd, self.tmp = tempfile.mkstemp(dir=self.path.parent,
                                            prefix=f".{self.path.name}.{os.getpid()}.",
                                            suffix=".part")
        except BaseException:
            self._let_go()
            raise
        os.close(fd)
        readable_by_all(self.tmp)

    def commit(self) -> None:
        try:
            os.replace(self.tmp, self.path)
        except OSError as err:
            self.discard()
            raise OutputError(f"cannot write {str(self.path)!r}: "
                              f"{err.strerror or err}") from None
        self._let_go()

    def discard(self) -> None:
        with contextlib.suppress(OSError):
            os.unlink(self.tmp)
        self._let_go()

    def _let_go(self) -> None:
        from .locks import release

        if self._claimed:
            self._claimed = False
            release(self.path)


class PendingH5:
    """An HDF5 file written in steps under a temporary name (PendingFile): ``finish``
    marks it complete or not and renames it into place (an interrupted run keeps what it
    finished), ``abandon`` deletes it (a failed one leaves nothing). With ``copy_from``,
    the file starts as a copy of that one, opened for writing (a resumed run)."""

    def __init__(self, path: str | os.PathLike, copy_from=None):
        import shutil

        import h5py

        self.pending = PendingFile(path)
        if copy_from is not None:
            shutil.copyfile(copy_from, self.pending.tmp)
        self.f = h5py.File(self.pending.tmp, "r+" if copy_from is not None else "w")

    def finish(self, complete: bool, elapsed: float) -> None:
        """Mark the file complete or not, close it and rename it into place."""
        self.f.attrs["complete"] = np.int8(complete)
        self.f.attrs["elapsed_s"] = float(elapsed)
        self.f.close()
        self.pending.commit()

    def abandon(self) -> None:
        with contextlib.suppress(Exception):
            self.f.close()
        self.pending.discard()


#: The attributes by which HDF5 ties dimension scales to datasets (remade, not copied).
SCALE_ATTRIBUTES = ("DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME")
#: Bytes of a dataset copied at a time by copy_compact.
COPY_BLOCK = 64 << 20


def copy_compact(src, dst, exclude: tuple = ()) -> None:
    """Every group, dataset and attribute of the open file ``src`` into the new file
    ``dst``, with the same layouts and dimension scales, but the objects named in
    ``exclude`` (and their members); what ``src`` freed is not copied. (HDF5's own object
    copy does not carry dimension scales between files.)"""
    import h5py

    objects = []
    src.visititems(lambda name, obj: None if any(
        name == e or name.startswith(e + "/") for e in exclude) else objects.append((name, obj)))
    for name, obj in objects:  # parents are visited before their members
        if isinstance(obj, h5py.Group):
            dst.create_group(name)
            continue
        ds = dst.create_dataset(name, shape=obj.shape, dtype=obj.dtype, chunks=obj.chunks,
                                fillvalue=obj.fillvalue if obj.chunks else None,
                                track_times=False)
        rows = max(1, COPY_BLOCK // max(1, obj.dtype.itemsize * int(np.prod(obj.shape[1:]))))
        for start in range(0, obj.shape[0] if obj.shape else 0, rows):
            ds[start:start + rows] = obj[start:start + rows]
        if not obj.shape:
            ds[()] = obj[()]
    for name, obj in [("", src), *objects]:
        target = dst[name] if name else dst
        for key, value in obj.attrs.items():
            if key not in SCALE_ATTRIBUTES:
                target.attrs[key] = value
        if isinstance(obj, h5py.Dataset) and h5py.h5ds.is_scale(obj.id):
            target.make_scale(obj.attrs.get("NAME", b"").decode() if isinstance(
                obj.attrs.get("NAME"), bytes) else str(obj.attrs.get("NAME", "")))
    for name, obj in objects:
        if isinstance(obj, h5py.Dataset):
            for axis, dim in enumerate(obj.dims):
                for scale in dim.values():
                    dst[name].dims[axis].attach_scale(dst[scale.name])


@contextlib.contextmanager
def atomic_h5(path: str | os.PathLike):
    """Open a new HDF5 file that appears at ``path`` only once the block completes."""
    import h5py

    pending = PendingFile(path)
    try:
        with h5py.File(pending.tmp, "w") as f:
            yield f
        pending.commit()
    except BaseException:
        pending.discard()
        raise


@contextlib.contextmanager
def open_results(path, file_kind: str):
    """Open a taichi_gear file that should be of kind ``file_kind`` (its ``kind``
    attribute) for reading; yields (the h5py file, its root attributes as a dict)."""
    import re

    import h5py

    with h5py.File(path, "r") as f:
        attrs = dict(f.attrs)
        if attrs.get("kind") != file_kind:
            raise ValueError(f"{path} is not a {file_kind} file (kind={attrs.get('kind')!r})")
        try:
            yield f, attrs
        except KeyError as err:  # a dataset (h5py) or an attribute (dict) that is not there
            found = re.search(r"object '([^']+)' doesn't exist", str(err))
            what = f"dataset {found.group(1)!r}" if found else f"attribute {err}"
            raise ValueError(f"{path} is a damaged {file_kind} file: its {what} is "
                             "missing") from None


def read_problem(path, err: Exception) -> str:
    """Why the file at ``path`` could not be read (``err``, what opening it raised), in
    plain words rather than HDF5's (which name buffers, addresses and the time)."""
    import errno
    import re

    path = Path(path)
    if not path.exists():
        return "no such file"
    if path.is_dir():
        return "it is a directory, not a file"
    if not isinstance(err, OSError):
        return str(err)
    text = str(err)
    if getattr(err, "errno", None) == errno.EACCES or "Permission denied" in text:
        return "permission denied"
    if "truncated file" in text:
        sizes = re.search(r"eof = (\d+).*stored_eof = (\d+)", text)
        return ("the file is truncated" + (f" ({int(sizes[1]):,} of {int(sizes[2]):,} bytes)"
                                           if sizes else "") + ": a write or copy that stopped")
    if "file signature not found" in text:
        return "not an HDF5 file"
    if "bad object header" in text or "bad symbol table" in text or "addr overflow" in text:
        return "a damaged HDF5 file"
    return "not a readable HDF5 file"


def resumable(out, file_kind: str, attrs: dict, *, ignore: tuple = ()) -> Path | None:
    """The interrupted ``file_kind`` file at ``out`` to go on with (--resume), after checking
    that this run, of root attributes ``attrs``, is the one that wrote it (its parameters,
    grids, numerics and version; not ``complete``, ``elapsed_s`` or the keys ``ignore``);
    None where there is no file yet."""
    from taichi_gear.params import ParameterError

    if out is None:
        raise ParameterError("--resume needs --out: the file to go on with")
    path = Path(out)
    if not path.exists():
        return None
    try:
        with open_results(path, file_kind) as (_, a):
            pass
    except (OSError, ValueError) as err:
        raise OutputError(f"{path} cannot be resumed: {read_problem(path, err)}") from None
    if bool(a.get("complete", 0)):
        raise OutputError(f"{path} is complete: nothing to resume")
    for key, value in attrs.items():
        if key in ("complete", "elapsed_s", *ignore):
            continue
        if key not in a:
            raise OutputError(f"{path} was written by another run (it has no {key}): "
                              "not resumed")
        same = (np.array_equal(np.asarray(a[key]), np.asarray(value), equal_nan=True)
                if not isinstance(value, str) else str(a[key]) == value)
        if not same:
            raise OutputError(f"{path} was written by another run ({key} = {a[key]!r}, "
                              f"this run {value!r}): not resumed")
    return path


def read_toml(path: Path, what: str, error: type[Exception]) -> dict:
    """The TOML table in ``path``; a missing file or bad TOML raises ``error`` with one
    line naming the file (``what`` says which kind of file it should be)."""
    import tomllib

    try:
        return tomllib.loads(Path(path).read_text())
    except OSError as err:
        raise error(f"cannot read {what} {path}: {err.strerror or err}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise error(f"{path}: not valid TOML ({err})") from None


def parameter_attributes(params: ModelParams, numerics: Numerics,
                         steps_per_period: int | None = None) -> dict:
    """Every model and numerics parameter as HDF5-storable attributes.

    ``steps_per_period``: the S one trajectory ran with, stored as ``steps_per_period``;
    None for a file of many points (S may differ between them), which stores the numerics'
    setting as ``numerics_steps_per_period`` (a number, or ``auto``) instead."""
    attrs = {}
    for key, value in params.to_dict().items():
        attrs[key] = value
    if params.backlash_value is None:  # the default: the phase average of D (NaN here)
        attrs["backlash_value"] = np.nan
    for key, value in numerics.to_dict().items():
        attrs[key] = value
    if steps_per_period is None:
        del attrs["steps_per_period"]
        attrs["numerics_steps_per_period"] = str(numerics.steps_per_period or "auto")
    else:
        attrs["steps_per_period"] = int(steps_per_period)
    attrs["version"] = __version__
    # booleans are not valid netCDF attributes: store them as 0/1
    return {k: (np.int8(v) if isinstance(v, bool) else v) for k, v in attrs.items()}


def write_attributes(obj, attrs: dict) -> None:
    for key, value in attrs.items():
        obj.attrs[key] = value


#: Numerics fields that files of an earlier version lack (their defaults then apply).
NUMERICS_ADDED_LATER = ("phase0", "integrator")


def model_attributes(attrs: dict) -> dict:
    """The ModelParams fields of a file's attributes. Files of earlier versions stored
    ``backlash`` as the traditional model's b (a number, also for five-state runs) and
    had no switches: there the model's own switches apply."""
    from dataclasses import fields

    attrs = dict(attrs)
    if not isinstance(attrs.get("backlash"), str):
        old = attrs.pop("backlash", None)
        attrs["backlash"] = attrs["free_damping"] = None
        attrs["backlash_value"] = old if attrs.get("model") == "traditional" else None
    value = attrs.get("backlash_value")
    if value is not None and not np.isfinite(value):
        attrs["backlash_value"] = None
    return {f.name: attrs[f.name] for f in fields(ModelParams)}


def model_and_numerics(attrs: dict) -> tuple[ModelParams, Numerics]:
    """Rebuild the parameter objects from the attributes :func:`parameter_attributes` wrote."""
    from dataclasses import fields

    def plain(value):
        if isinstance(value, bytes):
            return value.decode()
        return value.item() if isinstance(value, np.generic) else value

    attrs = dict(attrs)
    if "numerics_steps_per_period" in attrs:  # see parameter_attributes
        spp = plain(attrs["numerics_steps_per_period"])
        attrs["steps_per_period"] = None if spp == "auto" else int(spp)
    model = model_attributes({k: plain(v) for k, v in attrs.items()})
    numerics = {f.name: plain(attrs[f.name]) for f in fields(Numerics)
                if f.name in attrs or f.name not in NUMERICS_ADDED_LATER}
    numerics["lyapunov"] = bool(numerics["lyapunov"])
    numerics.setdefault("integrator", "rk4")  # files of earlier versions: RK4 ran
    return ModelParams(**model), Numerics(**numerics)
