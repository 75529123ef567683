"""The backend's CPU thread pool: pinned one worker per CPU when several threads are asked for.

Taichi initialises once per process, and this test process runs on one thread, so each case starts
a fresh interpreter with its own ``PANCAKE_FLUID_THREADS`` (on a script file: Taichi reads a
kernel's source).
"""

import json
import os
import subprocess
import sys

import pytest

import fluid

# Prints the pinned CPUs, the threads whose affinity is one CPU, and each thread's CPU time [clock
# ticks] spent in a parallel loop of about a second of work.
_PROBE = r"""
import json, os
import taichi as ti
import fluid

def cpu_ticks():
    out = {}
    for t in os.listdir("/proc/self/task"):
        fields = open(f"/proc/self/task/{t}/stat").read().rsplit(")", 1)[1].split()
        out[int(t)] = int(fields[11]) + int(fields[12])  # utime + stime
    return out

fluid.init_backend("cpu")
x = ti.field(ti.f32, 1 << 16)

@ti.kernel
def work(reps: ti.i32):
    for i in range(1 << 16):
        s = 0.0
        for k in range(reps):
            s = ti.sin(s + i * 1e-3)
        x[i] = s

work(1)  # compiled before the count starts
before = cpu_ticks()
work(4000)
after = cpu_ticks()
single = {t: sorted(os.sched_getaffinity(t)) for t in after if len(os.sched_getaffinity(t)) == 1}
print(json.dumps({
    "pinned": fluid.backend.pinned_cpus(),
    "single": {str(t): c for t, c in single.items()},
    "ticks": {str(t): after[t] - before.get(t, 0) for t in after},
}))
"""


def _probe(tmp_path, **env: str) -> subprocess.CompletedProcess:
    script = tmp_path / "probe.py"
    script.write_text(_PROBE)
    return subprocess.run(
        [sys.executable, str(script)],
        capture_output=True, text=True, timeout=300, env={**os.environ, **env},
    )  # fmt: skip


@pytest.mark.skipif(
    not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) < 2,
    reason="pinning is told apart from the default only with two CPUs or more",
)
def test_two_threads_pin_the_pool_one_worker_per_cpu_and_the_loops_run_on_them(tmp_path):
    p = _probe(tmp_path, PANCAKE_FLUID_THREADS="2")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    cpus = sorted(os.sched_getaffinity(0))
    assert out["pinned"] == cpus[:2]
    # exactly the two workers are pinned, one to each CPU
    assert sorted(c for [c] in out["single"].values()) == cpus[:2]
    # and they are the pool's workers: the parallel loop's CPU time is theirs
    total = sum(out["ticks"].values())
    theirs = sum(out["ticks"][t] for t in out["single"])
    assert total > 0
    assert theirs >= 0.8 * total, out["ticks"]
    assert all(out["ticks"][t] > 0 for t in out["single"]), out["ticks"]


def test_one_thread_or_pinning_off_pins_nothing(tmp_path):
    assert fluid.backend.num_threads() == 1  # this process (tests/fluid/conftest.py)
    assert fluid.backend.pinned_cpus() == []
    p = _probe(tmp_path, PANCAKE_FLUID_THREADS="2", PANCAKE_FLUID_PIN_THREADS="0")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["pinned"] == []


def test_a_bad_pin_setting_is_a_clear_error(tmp_path):
    p = _probe(tmp_path, PANCAKE_FLUID_THREADS="2", PANCAKE_FLUID_PIN_THREADS="yes")
    assert p.returncode != 0
    assert "PANCAKE_FLUID_PIN_THREADS must be 0 or 1, got 'yes'" in p.stderr
