"""Plain C99 + OpenMP port of the engine (c_engine.c), compiled on the spot.

The C source follows taichi_gear/engine/ ``integrate_points`` (the engine's grid step, no
history, no section-hit buffers) statement by statement. It is compiled with the first of
cc, gcc, clang found on PATH (``-O3 -march=native -ffp-contract=off -fopenmp -shared
-fPIC``, no fast-math; $TAICHI_GEAR_BENCH_MARCH replaces ``native``)
into ~/.cache/taichi_gear_bench (or $TAICHI_GEAR_BENCH_CACHE), keyed by a hash of the
source, the compiler and the flags, and loaded with ctypes.

    available() -> bool      a C compiler is there
    compile() -> float       compile now (ignoring the cache); seconds taken
    threads() -> int         OpenMP threads the library will use
    run(points, grid, consts, transient, record, n_max, lyapunov) -> dict
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from numpy.ctypeslib import ndpointer

SOURCE = Path(__file__).with_name("c_engine.c")
# $TAICHI_GEAR_BENCH_MARCH overrides -march=native, e.g. x86-64-v3 for a build that
# valgrind can run (it has no AVX-512), as benchmarks/instructions.py needs
MARCH = os.environ.get("TAICHI_GEAR_BENCH_MARCH", "native")
# -ffp-contract=off: no fused multiply-adds, whatever the compiler's default (gcc's ISO
# mode already says so; clang's default would fuse), so results stay bitwise the kernel's
FLAGS = ["-std=c99", "-O3", f"-march={MARCH}", "-ffp-contract=off", "-fopenmp", "-shared",
         "-fPIC"]
LIBS = ["-lm"]
N_COUNTERS = 8
STATUS_DIVERGED = 1

_lib = None


def _compiler() -> str | None:
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def available() -> bool:
    """True when a C compiler is on PATH."""
    return _compiler() is not None


def _cache_dir() -> Path:
    root = os.environ.get("TAICHI_GEAR_BENCH_CACHE")
    folder = Path(root) if root else Path.home() / ".cache" / "taichi_gear_bench"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-test"
        probe.touch()
        probe.unlink()
    except OSError:
        folder = Path(tempfile.gettempdir()) / "taichi_gear_bench"
        folder.mkdir(parents=True, exist_ok=True)
    return folder


def _library_path(cc: str) -> Path:
    key = hashlib.sha256()
    key.update(SOURCE.read_bytes())
    key.update(os.path.realpath(cc).encode())
    key.update(" ".join(FLAGS + LIBS).encode())
    return _cache_dir() / f"c_engine-{key.hexdigest()[:16]}.so"


def _require_compiler() -> str:
    cc = _compiler()
    if cc is None:
        raise RuntimeError("c_engine: no C compiler found on PATH (looked for cc, gcc, clang)")
    return cc


def _build(cc: str, target: Path) -> None:
    """Compile the source into ``target`` (written under a temporary name, then renamed)."""
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
    os.close(fd)
    try:
        cmd = [cc, *FLAGS, str(SOURCE), "-o", tmp, *LIBS]
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if res.returncode != 0:
            raise RuntimeError(f"c_engine: compilation failed:\n{' '.join(cmd)}\n{res.stderr}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _load(path: Path):
    global _lib
    lib = ctypes.CDLL(str(path))
    f64 = ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    i32 = ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")
    c_int, c_double = ctypes.c_int, ctypes.c_double
    lib.c_engine_run.restype = None
    lib.c_engine_run.argtypes = [
        c_int, f64, c_int, f64, f64, f64, i32,           # points, grid
        c_int, c_int, c_int,                             # transient, record, n_max
        c_double, c_double, c_double, c_double,          # consts
        c_int,                                           # lyapunov
        f64, i32, i32, f64, f64, i32,                    # outputs
    ]
    lib.c_engine_threads.restype = c_int
    lib.c_engine_threads.argtypes = []
    _lib = lib
    return lib


def compile() -> float:
    """Compile the C source now (the cache is refreshed, not consulted); return seconds."""
    cc = _require_compiler()
    target = _library_path(cc)
    t = time.perf_counter()
    _build(cc, target)
    elapsed = time.perf_counter() - t
    if _lib is None:
        _load(target)
    return elapsed


def _library():
    if _lib is not None:
        return _lib
    cc = _require_compiler()
    target = _library_path(cc)
    if not target.exists():
        _build(cc, target)
    return _load(target)


def threads() -> int:
    """Number of OpenMP threads the compiled library runs with."""
    return int(_library().c_engine_threads())


def run(points, grid, consts, transient, record, n_max, lyapunov) -> dict:
    """Integrate the points; see benchmarks/workload.py for the interface."""
    lib = _library()
    points = np.ascontiguousarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 5:
        raise ValueError(f"points must have shape (P, 5), got {points.shape}")
    stage = np.ascontiguousarray(grid.stage, dtype=np.float64)
    dphi = np.ascontiguousarray(grid.dphi, dtype=np.float64)
    phase0 = np.ascontiguousarray(grid.phase0, dtype=np.float64)
    zone = np.ascontiguousarray(grid.zone, dtype=np.int32)
    n_steps = dphi.shape[0]
    if stage.shape != (8, n_steps, 3) or phase0.shape != (n_steps,) or zone.shape != (n_steps,):
        raise ValueError("grid arrays do not match: stage (8, S, 3), dphi, phase0, zone (S,)")
    n = points.shape[0]
    transient, record, n_max = int(transient), int(record), int(n_max)

    strobe = np.full((n, record, 2), np.nan)
    counts = np.zeros((n, N_COUNTERS), dtype=np.int32)
    counts_at = np.zeros((n, n_max, N_COUNTERS), dtype=np.int32)
    tle = np.full(n, np.nan)
    monodromy = np.full((n, n_max, 4), np.nan)
    status = np.zeros(n, dtype=np.int32)
    if n:
        lib.c_engine_run(
            n, points, n_steps, stage, dphi, phase0, zone, transient, record, n_max,
            float(consts["free_damping"]), float(consts["line_single"]),
            float(consts["line_double"]), float(consts["divergence_limit"]),
            1 if lyapunov else 0, strobe, counts, counts_at, tle, monodromy, status)
    if not lyapunov:
        tle = np.full(n, np.nan)
    tle = np.where((status & STATUS_DIVERGED) != 0, np.nan, tle)
    return {"strobe": strobe, "counts": counts, "counts_at": counts_at, "tle": tle,
            "monodromy": monodromy.reshape(n, n_max, 2, 2), "status": status}

