"""HDF5 helpers shared by every results object: atomic writes and parameter attributes.

A file is written to a temporary name in the target folder and renamed into place when
complete, so a failed or interrupted write never leaves a half-written file behind.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np

from ._version import __version__
from .params import ModelParams, Numerics


class OutputError(OSError):
    """An output path that cannot be written; the message names the path."""


def check_writable(path: str | os.PathLike) -> Path:
    """Fail early, before any computation, if ``path`` cannot be created."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise OutputError(f"cannot write {str(path)!r}: it is a directory")
    if not folder.is_dir():
        raise OutputError(f"cannot write {str(path)!r}: folder {str(folder)!r} does not exist")
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-", delete=True):
            pass
    except OSError as err:
        raise OutputError(f"cannot write {str(path)!r}: {err.strerror or err}") from None
    return path


def readable_by_all(path) -> None:
    """Give a temporary file (mkstemp makes them 0600) the permissions of a file created
    normally under the current umask."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


@contextlib.contextmanager
def atomic_h5(path: str | os.PathLike):
    """Open a new HDF5 file that appears at ``path`` only once the block completes."""
    import h5py

    path = check_writable(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    os.close(fd)
    readable_by_all(tmp)
    try:
        with h5py.File(tmp, "w") as f:
            yield f
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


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


def parameter_attributes(params: ModelParams, numerics: Numerics, steps_per_period: int) -> dict:
    """Every model and numerics parameter as HDF5-storable attributes."""
    attrs = {}
    for key, value in params.to_dict().items():
        attrs[key] = value
    attrs["backlash"] = params.traditional_backlash
    for key, value in numerics.to_dict().items():
        attrs[key] = value
    attrs["steps_per_period"] = int(steps_per_period)
    attrs["version"] = __version__
    # booleans are not valid netCDF attributes: store them as 0/1
    return {k: (np.int8(v) if isinstance(v, bool) else v) for k, v in attrs.items()}


def write_attributes(obj, attrs: dict) -> None:
    for key, value in attrs.items():
        obj.attrs[key] = value


def model_and_numerics(attrs: dict) -> tuple[ModelParams, Numerics]:
    """Rebuild the parameter objects from the attributes :func:`parameter_attributes` wrote."""
    from dataclasses import fields

    def plain(value):
        if isinstance(value, bytes):
            return value.decode()
        return value.item() if isinstance(value, np.generic) else value

    model = {f.name: plain(attrs[f.name]) for f in fields(ModelParams)}
    numerics = {f.name: plain(attrs[f.name]) for f in fields(Numerics)}
    numerics["lyapunov"] = bool(numerics["lyapunov"])
    return ModelParams(**model), Numerics(**numerics)
