"""Taichi backend selection: one idempotent initialisation per process.

Taichi can be initialised only once per process without invalidating every field and kernel, so all
of ``fluid`` goes through :func:`init_backend`. Each world allocates its fields in a tree of its own
and frees it (:mod:`fluid.state`), so any number of :class:`fluid.FluidWorld` objects can be created
and dropped in the same process.

With several CPU threads, the workers of Taichi's thread pool are pinned one per CPU (as OpenMP's
``OMP_PROC_BIND`` does). The pool puts its workers to sleep after every parallel loop and wakes them
for the next, and Linux tends to wake a thread on the waking thread's CPU. Left free on a two-CPU
machine, the two workers had last run on the same CPU after 61-92 of 100 DFSPH iterations of the
benchmark's 10k dam break (``benchmarks/fluid_bench.py``; three processes), and an iteration took
3.7-3.9 ms, no faster than on one thread (3.3 ms); pinned, it took 2.0 ms.
"""

from __future__ import annotations

import os
import time
from typing import Literal

import taichi as ti

Arch = Literal["cpu", "cuda"]

ENV_ARCH = "PANCAKE_FLUID_ARCH"
ENV_THREADS = "PANCAKE_FLUID_THREADS"
ENV_PIN = "PANCAKE_FLUID_PIN_THREADS"
_VALID: tuple[str, ...] = ("cpu", "cuda")
_current: str | None = None
_pinned: list[int] = []  # the CPU each pool worker is pinned to, in the pool's order
# Looks at the thread list before giving up pinning [1], and the pause between them [s]: up to a
# second, since ti.init leaves a short-lived thread of its own behind (gone after about 60 ms here).
_PIN_LOOKS, _PIN_LOOK_INTERVAL = 100, 0.01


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


def _pin_requested(pin: bool | None) -> bool:
    if pin is not None:
        return bool(pin)
    env = os.environ.get(ENV_PIN, "1").strip()
    if env not in ("0", "1"):
        raise ValueError(f"{ENV_PIN} must be 0 or 1, got {env!r}")
    return env == "1"


def _native_threads() -> set[int]:
    """Thread ids of this process (Linux: /proc/self/task; elsewhere empty, and nothing is pinned)."""
    try:
        return {int(t) for t in os.listdir("/proc/self/task")}
    except OSError:
        return set()


def _pin_pool(before: set[int], threads: int) -> list[int]:
    """Pin Taichi's CPU thread pool, one worker per CPU of this process, and return the CPUs.

    ``before``: the thread ids from before ``ti.init``. Taichi's LLVM program starts its compile
    workers (``num_compile_threads``) and then the runtime's pool of ``cpu_max_num_threads``
    workers, so the pool is the last ``threads`` of the threads it started (ids rise in creation
    order). Another count means a passing thread (``ti.init`` itself leaves one behind for tens of
    milliseconds, newer than the pool's) or another layout: looked at again for up to a second
    until the count is the pool's, then nothing is pinned rather than a wrong thread.
    """
    if not hasattr(os, "sched_setaffinity"):
        return []
    expected = int(ti.lang.impl.current_cfg().num_compile_threads) + threads
    for _ in range(_PIN_LOOKS):
        created = sorted(_native_threads() - before)
        if len(created) == expected:
            cpus = sorted(os.sched_getaffinity(0))
            pinned = [cpus[k % len(cpus)] for k in range(threads)]
            for tid, cpu in zip(created[-threads:], pinned, strict=True):
                os.sched_setaffinity(tid, {cpu})
            return pinned
        time.sleep(_PIN_LOOK_INTERVAL)
    return []


def init_backend(arch: str | None = None, threads: int | None = None, pin: bool | None = None) -> str:
    """Initialise Taichi once for this process and return the backend name in use.

    Args:
        arch: ``"cpu"`` or ``"cuda"``; ``None`` reads ``$PANCAKE_FLUID_ARCH`` (default ``"cpu"``).
        threads: CPU threads for parallel loops; ``None`` reads ``$PANCAKE_FLUID_THREADS``, else one.
            One thread is the default because only it is deterministic: parallel loops add floats in
            the order their threads finish, so with several the same inputs give a different flow
            each run (a dam break's late front by several per cent). It is also often faster for a
            few thousand particles: every parallel loop pays a thread wake-up (tens of microseconds
            on a small VM), which dominates tiny scenes.
        pin: with several CPU threads, pin the pool's workers one per CPU (see the module
            docstring); ``None`` reads ``$PANCAKE_FLUID_PIN_THREADS`` (``0`` or ``1``), else pins.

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
    n_threads = _threads(threads)
    pin_pool = _pin_requested(pin)
    extra = {"cpu_max_num_threads": n_threads}
    before = _native_threads()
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
        if n_threads > 1 and pin_pool:
            _pinned[:] = _pin_pool(before, n_threads)
    _current = name
    return name


def current_arch() -> str | None:
    """The backend initialised by :func:`init_backend`, or ``None`` before the first call."""
    return _current


def pinned_cpus() -> list[int]:
    """The CPU each worker of Taichi's CPU thread pool is pinned to (empty: not pinned)."""
    return list(_pinned)


def num_threads() -> int:
    """CPU threads Taichi uses for parallel loops (one unless asked otherwise, see :func:`init_backend`)."""
    return int(ti.lang.impl.current_cfg().cpu_max_num_threads)
