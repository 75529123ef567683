"""Taichi backend selection: one idempotent initialisation per process.

Taichi can be initialised only once per process without invalidating every field and kernel, so all
of ``fluid`` goes through :func:`init_backend`. The solver allocates its data as ``ti.ndarray`` (not
global fields), so kernels compile once and any number of :class:`fluid.FluidWorld` objects can be
created and dropped in the same process.
"""

from __future__ import annotations

import os
from typing import Literal

import taichi as ti

Arch = Literal["cpu", "cuda"]

ENV_ARCH = "PANCAKE_FLUID_ARCH"
ENV_THREADS = "PANCAKE_FLUID_THREADS"
_VALID: tuple[str, ...] = ("cpu", "cuda")
_current: str | None = None


def requested_arch(arch: str | None = None) -> str:
    """Resolve the backend name: explicit ``arch``, else ``$PANCAKE_FLUID_ARCH``, else ``"cpu"``."""
    name = arch if arch is not None else os.environ.get(ENV_ARCH, "cpu")
    name = name.strip().lower()
    if name not in _VALID:
        raise ValueError(f"arch must be one of {_VALID} (or set {ENV_ARCH}), got {name!r}")
    return name


def _threads(threads: int | None) -> int:
    if threads is None:
        env = os.environ.get(ENV_THREADS)
        if not env:
            return 1
        try:
            threads = int(env)
        except ValueError as exc:
            raise ValueError(f"{ENV_THREADS} must be an integer >= 1, got {env!r}") from exc
    if not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    return threads


def init_backend(arch: str | None = None, threads: int | None = None) -> str:
    """Initialise Taichi once for this process and return the backend name in use.

    Args:
        arch: ``"cpu"`` or ``"cuda"``; ``None`` reads ``$PANCAKE_FLUID_ARCH`` (default ``"cpu"``).
        threads: CPU threads for parallel loops; ``None`` reads ``$PANCAKE_FLUID_THREADS``, else one.
            One thread is the default because only it is deterministic: parallel loops add floats in
            the order their threads finish, so with several the same inputs give a different flow
            each run (a dam break's late front by several per cent). It is also often faster for a
            few thousand particles: every parallel loop pays a thread wake-up (tens of microseconds
            on a small VM), which dominates tiny scenes.

    Calling again with the same (or no) arch is a no-op. Asking for another arch after the first
    initialisation raises ``RuntimeError``, since re-initialising Taichi would destroy the data of every
    live world. The offline kernel cache is on, so later processes skip most compilation.
    """
    global _current
    if _current is not None:
        if arch is not None and requested_arch(arch) != _current:
            raise RuntimeError(
                f"Taichi is already initialised on {_current!r} in this process; cannot switch to "
                f"{arch!r}. Set {ENV_ARCH} before the first FluidWorld is created."
            )
        return _current
    name = requested_arch(arch)
    extra = {"cpu_max_num_threads": _threads(threads)}
    if name == "cuda":
        ti.init(arch=ti.cuda, offline_cache=True, default_fp=ti.f32, log_level=ti.WARN, **extra)
        actual = ti.lang.impl.current_cfg().arch
        if actual != ti.cuda:
            raise RuntimeError(
                f"CUDA was requested ({ENV_ARCH}=cuda or arch='cuda') but Taichi fell back to {actual}; "
                "run on a machine with an NVIDIA GPU or use arch='cpu'."
            )
    else:
        ti.init(arch=ti.cpu, offline_cache=True, default_fp=ti.f32, log_level=ti.WARN, **extra)
    _current = name
    return name


def current_arch() -> str | None:
    """The backend initialised by :func:`init_backend`, or ``None`` before the first call."""
    return _current


def num_threads() -> int:
    """CPU threads Taichi uses for parallel loops (one unless asked otherwise, see :func:`init_backend`)."""
    return int(ti.lang.impl.current_cfg().cpu_max_num_threads)
