"""Taichi start-up: one place that initialises Taichi, lazily, for the whole package.

Nothing in taichi_gear imports Taichi at module import time except :mod:`taichi_gear.kernel`,
which is imported only when a computation starts; ``taichi-gear --help`` stays instant.
"""

from __future__ import annotations

import os

ARCHES = ("auto", "cpu", "cuda", "vulkan")

_initialised: str | None = None


def ensure_taichi(arch: str = "cpu") -> str:
    """Initialise Taichi once (float64, offline kernel cache on); return the arch in use.

    ``auto`` picks CUDA when present, else the CPU.
    """
    global _initialised
    if _initialised is not None:
        return _initialised
    if arch not in ARCHES:
        raise ValueError(f"arch must be one of {', '.join(ARCHES)}, got {arch!r}")
    os.environ.setdefault("TI_LOG_LEVEL", "warn")
    import taichi as ti

    choice = {"cpu": ti.cpu, "cuda": ti.cuda, "vulkan": ti.vulkan, "auto": None}[arch]
    if choice is None:
        choice = ti.cuda if _cuda_available(ti) else ti.cpu
    ti.init(arch=choice, default_fp=ti.f64, default_ip=ti.i32, offline_cache=True)
    _initialised = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
    return _initialised


def _cuda_available(ti) -> bool:
    try:
        return bool(ti._lib.core.with_cuda()) and os.path.exists("/dev/nvidia0")
    except Exception:  # pragma: no cover - depends on the build
        return False
