"""Taichi start-up: one place that initialises Taichi, lazily, for the whole package.

Nothing in taichi_gear imports Taichi at module import time except the kernel's modules
(engine.kernel and the layers below it), which are imported only when a computation
starts; ``taichi-gear --help`` stays instant.
"""

from __future__ import annotations

import contextlib
import ctypes.util
import io
import os
import sys
import warnings
from pathlib import Path

from taichi_gear.errors import UserError

ARCHES = ("auto", "cpu", "cuda", "vulkan")

_initialised: str | None = None
#: The arch this process was asked to run on (use_arch); the CPU unless said otherwise.
_requested = "cpu"
#: The Taichi arch names that each requestable arch may run as.
_RUNNING_AS = {"cpu": ("x64", "arm64"), "cuda": ("cuda",), "vulkan": ("vulkan",)}


class BackendError(RuntimeError, UserError):
    """The requested Taichi backend cannot be started; the message names it."""


def use_arch(arch: str) -> None:
    """Choose the arch of this process, once, without starting Taichi: every computation
    after this runs there (the job functions call it with their ``arch`` argument).

    ``auto`` picks CUDA when present, else the CPU. Taichi runs on one arch per process:
    a request for another arch than the one running raises :class:`BackendError`
    (``auto`` takes the one running)."""
    global _requested
    if arch not in ARCHES:
        raise ValueError(f"arch must be one of {', '.join(ARCHES)}, got {arch!r}")
    if _initialised is not None and arch != "auto" and _initialised not in _RUNNING_AS[arch]:
        raise BackendError(f"arch {arch!r} requested, but Taichi is already running on "
                           f"{_initialised!r} in this process (one arch per process)")
    if _initialised is None:
        _requested = arch


def requested_arch() -> str:
    """The arch this process was asked to run on (one of ARCHES)."""
    return _requested


def on_cpu() -> bool:
    """Whether this process computes on the CPU, known without starting Taichi."""
    if _initialised is not None:
        return _initialised in _RUNNING_AS["cpu"]
    if _requested == "auto":
        return ctypes.util.find_library("cuda") is None
    return _requested == "cpu"


#: Taichi 1.7 calls locale.getdefaultlocale, which Python 3.11+ deprecates: a warning of
#: Taichi's own that no run of ours should show (pytest's filter covers only the tests).
warnings.filterwarnings("ignore", message=r".*getdefaultlocale", category=DeprecationWarning,
                        module="taichi")


def ensure_taichi(arch: str | None = None) -> str:
    """Initialise Taichi once (float64, IEEE semantics, offline kernel cache on) on the arch
    of :func:`use_arch` (or ``arch``, chosen through it); return the arch in use."""
    global _initialised
    if arch is not None:
        use_arch(arch)
    if _initialised is not None:
        return _initialised
    arch = _requested
    os.environ.setdefault("TI_LOG_LEVEL", "warn")
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
    import taichi as ti

    # auto: CUDA when its driver library is there (Taichi falls back to the CPU if the
    # device then fails), else straight to the CPU without Taichi's warnings
    cuda_driver = ctypes.util.find_library("cuda") is not None
    if arch == "cuda" and not cuda_driver:  # say so before Taichi logs its own warning
        raise BackendError("arch 'cuda' is not available here: no CUDA driver (libcuda) "
                           "found; use --arch cpu or auto")
    choice = {"cpu": ti.cpu, "cuda": ti.cuda, "vulkan": ti.vulkan,
              "auto": ti.cuda if cuda_driver else ti.cpu}[arch]
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # ti.init prints its arch on stdout
            # fast_math off: IEEE float64 (no reassociation, NaN and Inf kept), so results
            # do not depend on what the compiler chose to fuse, and NaN checks hold
            # advanced_optimization off: Taichi's own IR passes grow faster than linearly
            # with the lane-blocked kernel (L = 8: minutes); LLVM still optimises the code,
            # and the kernel runs as fast (see benchmarks/lanes.py)
            ti.init(arch=choice, default_fp=ti.f64, default_ip=ti.i32, offline_cache=True,
                    fast_math=False, advanced_optimization=False,
                    enable_fallback=(arch == "auto"))
    except RuntimeError as err:
        raise BackendError(f"arch {arch!r} is not available here ({err})") from None
    _plain_source_positions(ti)
    _remembered_sources(ti)
    _initialised = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
    return _initialised


def current_arch() -> str:
    """The Taichi arch this process runs on ("x64", "cuda", …); starts the chosen backend
    if none was started yet."""
    return _initialised or ensure_taichi()


def _plain_source_positions(ti) -> None:
    """Make Taichi 1.7's per-node source positions cheap.

    Every time a kernel is materialised (on each run, also when its compiled code then
    comes from the offline cache), Taichi's AST transformer formats a caret-marked,
    text-wrapped source excerpt for every syntax node it visits, in case a compile error
    needs one. For our kernel that is 17,000 excerpts and 0.4 s of the 0.9 s a run takes to
    get its kernel ready. This replaces the excerpt with the file, line, function and
    source line: what a compile error then shows. It holds for every kernel compiled in
    the process, a caller's own included. Only for the Taichi 1.7 series, whose
    ``ASTTransformerContext`` it was written against; other versions are left alone.
    """
    if tuple(ti.__version__[:2]) != (1, 7):
        return
    from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext

    def get_pos_info(self, node):
        return (f'File "{self.file}", line {node.lineno + self.lineno_offset}, in '
                f"{self.func.func.__name__}:\n{self.src[node.lineno - 1]}\n")

    ASTTransformerContext.get_pos_info = get_pos_info


def _remembered_sources(ti) -> None:
    """Make Taichi 1.7 look up each function's source once a process.

    Taichi inlines a ``ti.func`` at every call, and at every call it looks the function's
    source up again through ``inspect`` (the module of its file, the file's lines, the
    function's block by tokenizing): 300 to 500 times for each variant of our kernel, and
    a quarter of the time a variant takes to get ready in each process. The source of a
    function does not change while a process runs (its code object would not follow),
    so the first answer is kept. Only for the Taichi 1.7 series, whose ``kernel_impl``
    calls these two functions; other versions are left alone.
    """
    if tuple(ti.__version__[:2]) != (1, 7):
        return
    import functools

    from taichi.lang import kernel_impl

    for name in ("getsourcefile", "getsourcelines"):
        found = getattr(kernel_impl, name)
        if not hasattr(found, "cache_info"):
            setattr(kernel_impl, name, functools.lru_cache(maxsize=None)(found))


def announce_compilation(variant: str) -> Path | None:
    """Say on stderr that a kernel variant is being compiled, the first time it is used
    with this version (Taichi keeps it in its offline cache afterwards).

    Returns the marker file to create once the kernel has run, or None if already there."""
    import taichi as ti

    from taichi_gear._version import __version__

    folder = Path(ti.lang.impl.current_cfg().offline_cache_file_path)
    marker = folder / f"taichi_gear-{__version__}-{_initialised}-{variant}.compiled"
    if marker.exists():
        return None
    print(f"compiling the Taichi kernel ({variant}); this happens once, later runs use the "
          "cache ...", file=sys.stderr, flush=True)
    return marker


def mark_compiled(marker: Path | None) -> None:
    if marker is not None:
        with contextlib.suppress(OSError):
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.touch()
