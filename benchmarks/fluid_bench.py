"""Fluid benchmark: our Taichi SPH against SPlisHSPlasH on the same 3D dam break, and the game's pour.

    python benchmarks/fluid_bench.py               # 2k, 10k, 50k particles, all solvers, and the pour
    python benchmarks/fluid_bench.py --sizes 2000 10000 --threads 1 2   # each code at 1 and 2 threads
    python benchmarks/fluid_bench.py --sizes 10000 --tolerances 0.001 0.0003 --no-pour
    python benchmarks/fluid_bench.py --sizes 10000 --solvers dfsph --threads 1 2 --repeat 3 --no-pour
    python benchmarks/fluid_bench.py --arch cuda --sizes 100000 --solvers dfsph --no-splash --no-pour  # GPU

Dam break: a 1 m water cube in the corner of a 4 x 3 x 1.5 m box, no surface tension, the same
fluid in both codes (rest density 1000 kg/m^3, viscosity 0.5 Pa s). Each run is a fresh process
(Taichi initialises once per process; SPlisHSPlasH keeps global state), timed over the same
simulated window per size. Both codes take the substeps their CFL rule allows, up to 5 ms;
``--frame-dt 0.00417`` steps ours in the kitchen's 1/240 s frames instead. SPlisHSPlasH (PyPI
``pysplishsplash``, install with ``pip install -e .[bench]``) needs the system's libGLdispatch.so.0
preloaded to import headless; this script finds it with ``ldconfig -p`` and sets LD_PRELOAD for its
worker. Its boundaries are Akinci 2012 particles sampled from a box mesh written here (absolute
paths).

Reported: wall seconds per simulated second, particle-steps per second (particles x substeps / wall
second), the substeps taken, two density errors, each the largest of five sample times: the max
error (max over particles of rho/rho0 - 1) and the mean compression (mean over particles of
max(rho/rho0 - 1, 0), the average density error SPlisHSPlasH's ``maxError`` bounds and the SPH
literature reports), the surge front at the end (``fluid.validation.surge_front``, as the Martin &
Moyce test measures it [m]: both codes must simulate the same flow), and the threads. The iterative
solvers (PCISPH, DFSPH, both codes) run at each ``--tolerances`` value (mean relative density error
a solve leaves: ours ``*_tolerance``, SPlisHSPlasH ``maxError`` in per cent; DFSPH's divergence solve
at both codes' default, 0.1 %), and the ratio is given
at equal accuracy: the fastest run of each code whose error is within a bar (max error 1, 2, 3 %;
mean compression 1, 0.1 %), so a fast but compressed run never counts against an accurate one.
Timings on a shared machine are noisy (a burst of load from elsewhere can halve a run's speed): the
two codes' matching runs go in turn, so that a burst hits both alike, and ``--repeat K`` runs every
row K times and reports its fastest run (the least disturbed, as ``timeit`` does) and its slowest's
time. ``steal`` is the share of the machine's CPU time the hypervisor took during that run (from
/proc/stat; 10-23 % in some 10 s windows on the 2-core machine these figures come from). Rerun
before trusting a ratio. Not a test.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

BOX = (4.0, 3.0, 1.5)  # x, y (width), z (height) [m]
CUBE = 1.0  # [m]
RHO0 = 1000.0
# mu of eq. (6) [Pa s]; SPlisHSPlasH's standard viscosity takes the kinematic nu = mu / rho0 [m^2/s],
# in its method's sub-block of the material (a plain "viscosity" key is not read by 2.19, which then
# ran its default 0.01 m^2/s: a fluid 20 times as viscous as ours)
VISCOSITY = 0.5
SPLASH_METHODS = {"WCSPH": 0, "PCISPH": 1, "DFSPH": 4}
SOLVERS = ("wcsph", "pcisph", "dfsph")  # ours, by fluid.SolverKind value; SPlisHSPlasH's by name
POUR_RATE_HZ = 60  # the kitchen steps its batter once per 60 Hz command (sim.batter) [Hz]
# DFSPH's divergence solve, both codes: mean relative density change per substep (SPlisHSPlasH's
# maxErrorV, in per cent there; the default of both) [1]. The density solve runs at each tolerance.
DIVERGENCE_TOLERANCE = 0.001
EQUAL_ACCURACY_BARS = {"max_err": (0.01, 0.02, 0.03), "mean_err": (0.01, 0.001)}  # [1]
ERROR_NAMES = {"max_err": "max density error", "mean_err": "mean compression"}
GOAL_MAX_ERROR = 0.01  # the fluid issue's "equal accuracy" [1]


def radius_for(n: int) -> float:
    """Particle radius giving about n particles in the 1 m cube (spacing 2r)."""
    return 0.5 * CUBE / round(n ** (1 / 3))


def sim_window(n: int) -> float:
    """Simulated seconds timed per size (shorter for bigger runs; the same for every solver)."""
    return 0.6 if n <= 3000 else (0.3 if n <= 15000 else 0.12)


# ---------------------------------------------------------------- workers (one process each)
def worker_ours(solver: str, n: int, t_end: float, tol: float, frame_dt: float = 0.0) -> dict:
    import fluid
    from fluid import FluidConfig, FluidWorld, SolverKind, presets
    from fluid.validation import surge_front

    arch = fluid.init_backend()  # $PANCAKE_FLUID_ARCH, which --arch sets (default cpu)
    import dataclasses

    r = radius_for(n)
    pre = dataclasses.replace(
        presets.WATER, rest_density=RHO0, viscosity=VISCOSITY, surface_tension=0.0, stiffness=2000.0
    )  # c = 45 m/s: ten times the ~4.4 m/s surge of a 1 m column
    cfg = FluidConfig(
        preset=pre,
        particle_radius=r,
        solver=SolverKind(solver),
        domain_min=(-0.05, -0.05, -0.05),
        domain_max=(BOX[0] + 0.05, BOX[1] + 0.05, BOX[2] + 0.05),
        capacity=int(n * 1.2) + 100,
        boundary_capacity=16,
        pcisph_tolerance=tol,
        dfsph_tolerance=tol,  # as SPlisHSPlasH's maxError (there in per cent)
        dfsph_divergence_tolerance=DIVERGENCE_TOLERANCE,
        max_dt=0.005 if solver == "dfsph" else 1 / 240,  # SPlisHSPlasH's cflMaxTimeStepSize
    )
    w = FluidWorld(cfg)
    w.add_static_box_boundary((0.0, 0.0, 0.0), BOX, inside=True, friction=0.0)
    count = w.emit_box((0.0, 0.0, 0.0), (CUBE, CUBE, CUBE))
    w.warm_up()  # compile outside the timing, without a step: both codes start from rest
    samples = np.linspace(0, t_end, 6)[1:]
    wall, substeps, t, errs, means = 0.0, 0, 0.0, [], []
    for ts in samples:
        # By default one step per sample window: the CFL rule picks the substeps (up to max_dt), as
        # SPlisHSPlasH runs free. Frames of frame_dt (the kitchen's 1/240 s) cut each frame into
        # equal substeps, shorter than the rule allows.
        while t < ts - 1e-9:
            dt = min(frame_dt, ts - t) if frame_dt > 0 else ts - t
            t0 = time.perf_counter()
            info = w.step(dt)
            wall += time.perf_counter() - t0
            substeps += info.substeps
            t += dt
        rel = w.densities() / RHO0 - 1.0
        errs.append(float(rel.max()))
        means.append(float(np.maximum(rel, 0.0).mean()))
    return {
        "front": surge_front(w.positions(), 0.0, w.spacing, 2.0 * w.spacing),
        "n": count,
        "sim": t,
        "wall": wall,
        "substeps": substeps,
        "max_err": max(errs),
        "mean_err": max(means),
        "threads": fluid.backend.num_threads(),
        "pinned": fluid.backend.pinned_cpus(),
        "arch": arch,
    }


def _unit_box_obj(path: str) -> None:
    v = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
    quads = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    with open(path, "w") as f:
        for p in v:
            f.write("v {:g} {:g} {:g}\n".format(*p))
        for a, b, c, d in quads:
            f.write(f"f {a} {b} {c}\nf {a} {c} {d}\n")


def worker_splash(method: str, n: int, t_end: float, tol: float) -> dict:
    import pysplishsplash as sph

    from fluid.validation import surge_front

    r = radius_for(n)
    tmp = tempfile.mkdtemp(prefix="splash_bench_")
    box_obj = os.path.join(tmp, "UnitBox.obj")
    _unit_box_obj(box_obj)
    solver_block = {
        "maxIterations": 100, "maxError": 100 * tol, "maxErrorV": 100 * DIVERGENCE_TOLERANCE,
        "stiffness": 50000, "exponent": 7,
    }  # fmt: skip
    scene = {
        "Configuration": {
            "particleRadius": r,
            "density0": RHO0,
            "simulationMethod": SPLASH_METHODS[method],
            "gravitation": [0, -9.81, 0],  # y up in SPlisHSPlasH
            "timeStepSize": 0.001,
            "cflMethod": 1,
            "cflFactor": 1.0,  # dt <= 0.4 * 2r / v_max, the CFL rule of ours
            "cflMaxTimeStepSize": 0.005,
            "boundaryHandlingMethod": 0,  # Akinci et al. 2012
            "stopAt": t_end,
            "enableVTKExport": False,
            "enablePartioExport": False,
            "enableRigidBodyExport": False,
            "enableStateExport": False,
            **solver_block,
            method: dict(solver_block),  # per-solver sub-block (newer scene format)
        },
        "Materials": [
            {
                "id": "Fluid",
                "viscosityMethod": 1,
                "Standard viscosity": {"viscosity": VISCOSITY / RHO0},
                "surfaceTension": 0.0,
            }
        ],
        "RigidBodies": [
            {
                "geometryFile": box_obj,
                "translation": [BOX[0] / 2, BOX[2] / 2, BOX[1] / 2],
                "rotationAxis": [1, 0, 0],
                "rotationAngle": 0,
                "scale": [BOX[0], BOX[2], BOX[1]],
                "isDynamic": False,
                "isWall": True,
                "mapInvert": True,
                "mapResolution": [20, 20, 20],
            }
        ],
        # SPlisHSPlasH fills a block with one spacing fewer per axis than ours fills the same cube
        # (its count is about round(length / spacing) - 1: 12^3 against 13^3 at 2k); one spacing more,
        # far from a rounding tie, gives both codes the same 2197, 10648 and 50653 particles.
        "FluidBlocks": [
            {"id": "Fluid", "denseMode": 0, "start": [0.0, 0.0, 0.0], "end": [CUBE + 2.0 * r] * 3}
        ],
    }
    scene_file = os.path.join(tmp, "dambreak.json")
    with open(scene_file, "w") as f:
        json.dump(scene, f)
    base = sph.Exec.SimulatorBase()
    base.init(useGui=False, outputDir=tmp, sceneFile=scene_file)
    samples = list(np.linspace(0, t_end, 6)[1:])
    state = {"steps": 0, "sampling": 0.0, "errs": [], "means": [], "start": 0.0}

    def on_step() -> None:  # called by SPlisHSPlasH after every time step
        state["steps"] += 1
        t = sph.TimeManager.getCurrent().getTime()
        if samples and t >= samples[0] - 1e-9:
            t0 = time.perf_counter()
            samples.pop(0)
            model = sph.Simulation.getCurrent().getFluidModel(0)
            count = model.numActiveParticles()
            rel = np.array([model.getDensity(i) for i in range(count)]) / RHO0 - 1.0
            state["errs"].append(float(rel.max()))
            state["means"].append(float(np.maximum(rel, 0.0).mean()))
            state["sampling"] += time.perf_counter() - t0
            if not samples:  # done: report now, SPlisHSPlasH 2.19 crashes in its own cleanup
                wall = time.perf_counter() - state["start"] - state["sampling"]
                threads = int(os.environ.get("OMP_NUM_THREADS", os.cpu_count() or 1))
                y_up = np.array([model.getPosition(i) for i in range(count)])
                front = surge_front(y_up[:, [0, 2, 1]], 0.0, 2.0 * r, 4.0 * r)
                res = {"front": front, "n": count, "sim": t, "wall": wall, "substeps": state["steps"],
                       "max_err": max(state["errs"]), "mean_err": max(state["means"]),
                       "threads": threads}  # fmt: skip
                print(json.dumps(res), flush=True)
                os._exit(0)

    base.setTimeStepCB(on_step)
    base.setValueFloat(base.STOP_AT, 2.0 * t_end)  # the callback ends the run at t_end
    state["start"] = time.perf_counter()
    base.run()
    return {"error": "SPlisHSPlasH stopped before the last sample"}


def worker_pour(solver: str, radius: float, t_end: float) -> dict:
    """The game's pour: 100 mL of batter in an 8 cm cup tilted over the griddle (z = 0 its top), with
    the kitchen's batter solver settings (``sim.batter.batter_solver_settings``) and ``solver``."""
    import fluid
    from fluid import FluidConfig, FluidWorld, SolverKind, presets
    from sim.batter import batter_solver_settings
    from sim.config import BatterConfig

    arch = fluid.init_backend()  # $PANCAKE_FLUID_ARCH, which --arch sets (default cpu)
    cup_r, cup_h, volume = 0.04, 0.10, 100e-6
    cfg = FluidConfig(
        preset=presets.BATTER,
        particle_radius=radius,
        **{**batter_solver_settings(BatterConfig()), "solver": SolverKind(solver)},
        domain_min=(-0.3, -0.3, -0.05),
        domain_max=(0.3, 0.3, 0.35),
        capacity=6000,
        boundary_capacity=12000,
    )
    w = FluidWorld(cfg)
    w.add_static_box_boundary((-0.2, -0.2, -0.03), (0.2, 0.2, 0.0), inside=False, friction=1.0)  # griddle
    cup = w.add_rigid_body("cup", fluid.sample_cylinder_cup(cup_r, cup_h, w.spacing))
    base = np.array([0.0, -0.06, 0.12])
    w.set_body_state(cup, base, (1, 0, 0, 0), (0, 0, 0), (0, 0, 0))
    # as many lattice layers as 100 mL needs (the kitchen keeps centres a spacing off the cup wall)
    s = w.spacing
    g = (np.arange(-40, 40) + 0.5) * s
    per_layer = int(np.sum(np.hypot(*np.meshgrid(g, g)) <= cup_r - s + 1e-9))
    layers = math.ceil(volume / w.particle_volume / per_layer)
    n = w.emit_cylinder(base + np.array([0.0, 0.0, s]), cup_r - 0.5 * s, layers * s)
    w.warm_up()  # compile outside the timing
    omega = 2.0  # rad/s about +x: the rim swings toward +y, over the griddle
    wall, substeps, t = 0.0, 0, 0.0
    steps = round(t_end * POUR_RATE_HZ)
    for k in range(steps):
        tilting = k < 0.9 * POUR_RATE_HZ
        w.set_body_state(
            cup,
            base,
            (math.cos(omega * min(t, 0.9) / 2), math.sin(omega * min(t, 0.9) / 2), 0.0, 0.0),
            (0, 0, 0),
            (omega if tilting else 0.0, 0.0, 0.0),
        )
        t0 = time.perf_counter()
        info = w.step(1 / POUR_RATE_HZ)
        wall += time.perf_counter() - t0
        substeps += info.substeps
        t += 1 / POUR_RATE_HZ
    on_griddle = w.count_in_box((-0.2, -0.2, 0.0), (0.2, 0.2, 0.03))
    return {
        "n": n,
        "sim": t,
        "wall": wall,
        "substeps": substeps,
        "max_err": float(info.max_density_error),
        "threads": fluid.backend.num_threads(),
        "on_griddle": on_griddle,
        "spacing": w.spacing,
        "arch": arch,
    }


# ---------------------------------------------------------------- driver
def _gl_dispatch() -> str | None:
    try:
        out = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    for line in out.splitlines():
        if "libGLdispatch.so.0" in line and "=>" in line:
            return line.split("=>")[1].strip()
    return None


def _cpu_ticks() -> tuple[int, int] | None:
    """(steal, total) clock ticks of all CPUs since boot, from /proc/stat (None off Linux): steal is
    time the hypervisor ran something else while this machine's CPUs had work."""
    try:
        with open("/proc/stat") as f:
            ticks = [int(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return (ticks[7] if len(ticks) > 7 else 0), sum(ticks)


def _steal_share(before: tuple[int, int] | None) -> float:
    """The share of the CPUs' time since ``before`` (``_cpu_ticks()``) that the hypervisor took
    (NaN where unknown)."""
    after = _cpu_ticks()
    if before is None or after is None or after[1] <= before[1]:
        return math.nan
    return (after[0] - before[0]) / (after[1] - before[1])


def _run(args: list[str], threads: int, preload: str | None = None, timeout: float = 900) -> dict:
    # both codes' threads bound to CPUs: ours pins its pool (fluid.backend), OpenMP on OMP_PROC_BIND
    env = {"OMP_PROC_BIND": "true", **os.environ}
    env.update(PANCAKE_FLUID_THREADS=str(threads), OMP_NUM_THREADS=str(threads))
    if preload:
        env["LD_PRELOAD"] = preload
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", *args]
    ticks = _cpu_ticks()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout:.0f} s"}
    for line in reversed(p.stdout.splitlines()):
        if line.startswith("{"):
            return {**json.loads(line), "load": os.getloadavg()[0], "steal": _steal_share(ticks)}
    tail = (p.stderr or p.stdout).strip().splitlines()[-3:]  # a traceback's last line is its message
    return {"error": f"exit {p.returncode}: {' | '.join(reversed(tail))}"}


def _threads(res: dict) -> str:
    """The thread count of a run, or ``gpu`` for ours on CUDA."""
    return "gpu" if res.get("arch") == "cuda" else str(res["threads"])


def _row(name: str, res: dict) -> str:
    if "error" in res:
        return f"| {name:<22} | {'-':>6} | {'failed: ' + res['error'][:70]}"
    s_per_s, slowest = res["wall"] / res["sim"], res.get("wall_max", res["wall"]) / res["sim"]
    psteps = res["n"] * res["substeps"] / res["wall"]
    return (
        f"| {name:<22} | {res['n']:>6} | {s_per_s:>10.2f} | {slowest:>7.2f} | {psteps:>12.3g} |"
        f" {100 * res['max_err']:>8.2f} % |"
        f" {100 * res['mean_err']:>8.3f} % | {res['substeps']:>8} | {res['front']:>7.2f} | {_threads(res):>3} |"
        f" {res['load']:>4.1f} | {100 * res['steal']:>5.1f} |"
    )


def _configs(
    code: str,
    n: int,
    t_end: float,
    tolerances: list[float],
    threads: list[int],
    solvers: list[str],
    frame_dt: float,
):
    """(row name, worker arguments, thread count) of one code's runs at one size: each solver, the
    iterative ones at every tolerance, each at every thread count (named in the row when there are
    several; ``frame_dt``: ours steps in frames of that length [s], 0 = free; SPlisHSPlasH always
    runs free)."""
    label = "ours" if code == "ours" else "SPlisHSPlasH"
    for solver in solvers:
        iterative = solver != "wcsph"
        for tol in tolerances if iterative else tolerances[:1]:
            for count in threads:
                name = f"{label} {solver.upper()}" + (f" {100 * tol:g} %" if iterative else "")
                name += f" x{count}" if len(threads) > 1 else ""
                frame = [str(frame_dt)] if code == "ours" else []
                method = solver if code == "ours" else solver.upper()
                yield name, [code, method, str(n), str(t_end), str(tol), *frame], count


def _size_runs(
    n: int,
    t_end: float,
    tolerances: list[float],
    threads: list[int],
    solvers: list[str],
    preload: str | None,
    frame_dt: float,
    repeat: int,
) -> dict:
    """Every run at one size, ours always, SPlisHSPlasH when its library can be preloaded: the two
    codes' matching runs in turn, so that a burst of load on the shared machine hits both alike, for
    ``repeat`` rounds; per row the fastest run (by wall time), with the slowest's wall time added as
    ``"wall_max"``."""
    codes = ["ours"] + (["splash"] if preload is not None else [])
    runs = [list(_configs(code, n, t_end, tolerances, threads, solvers, frame_dt)) for code in codes]
    order = [run for pair in zip(*runs, strict=True) for run in pair]
    results: dict[str, dict] = {name: {} for code_runs in runs for name, _, _ in code_runs}
    for _ in range(repeat):
        for name, args, count in order:
            res = _run(args, count, preload if args[0] == "splash" else None)
            prev = results[name]
            if not prev or "error" in prev:
                results[name] = res
            elif "error" not in res:
                slowest = max(prev.get("wall_max", prev["wall"]), res["wall"])
                results[name] = {**min(prev, res, key=lambda r: r["wall"]), "wall_max": slowest}
    return results


def _fastest(
    results: dict, code: str, key: str = "max_err", bar: float = math.inf
) -> tuple[str, float] | None:
    """(name, wall s per simulated s) of ``code``'s fastest finished run with ``results[key] <= bar``."""
    fits = {
        k: v["wall"] / v["sim"]
        for k, v in results.items()
        if k.startswith(code) and "error" not in v and v[key] <= bar
    }
    return min(fits.items(), key=lambda kv: kv[1]) if fits else None


def _equal_accuracy(results: dict, n: int, t_end: float) -> list[str]:
    """Ratio lines ours / SPlisHSPlasH of the fastest runs within each density-error bar, then the
    issue's goal: ours within max error 1 % against SPlisHSPlasH's fastest run at any accuracy (its best
    solver, which need not reach the bar)."""
    lines = []
    for key, bar in ((key, bar) for key, bars in EQUAL_ACCURACY_BARS.items() for bar in bars):
        o, t = _fastest(results, "ours", key, bar), _fastest(results, "SPlisH", key, bar)
        head = f"| n~{n}, {ERROR_NAMES[key]} <= {100 * bar:g} %:"
        if o and t:
            lines.append(f"{head} {o[0]} / {t[0]} = {o[1] / t[1]:.2f} (wall s per simulated s, {t_end} s) |")
        else:
            missing = " and ".join(c for c, b in (("ours", o), ("SPlisHSPlasH", t)) if b is None)
            lines.append(f"{head} no run of {missing} within the bar |")
    if any(v.get("arch") == "cuda" for v in results.values()):
        for bar in (math.inf, GOAL_MAX_ERROR):
            o = _fastest(results, "ours", "max_err", bar)
            within = "at any error" if bar == math.inf else f"within max error {100 * bar:g} %"
            if o:
                lines.append(f"| n~{n}, ours on the GPU {within}: {o[0]}, real-time factor {1 / o[1]:.2f} |")
    o, t = _fastest(results, "ours", "max_err", GOAL_MAX_ERROR), _fastest(results, "SPlisH")
    if o and t:
        lines.append(
            f"| n~{n}, goal: ours within max error {100 * GOAL_MAX_ERROR:g} % against SPlisHSPlasH's fastest"
            f" at any error: {o[0]} / {t[0]} = {o[1] / t[1]:.2f} |"
        )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[2000, 10000, 50000])
    ap.add_argument(
        "--threads", type=int, nargs="+", default=[2],
        help="thread counts every dam-break run takes in turn (the pour: the first); the ratios "
        "take each code's fastest run, so '1 2' compares each at its best on two cores",
    )  # fmt: skip
    ap.add_argument(
        "--tolerances", type=float, nargs="+", default=[0.001, 0.0003, 0.0002, 0.0001],
        help="mean relative density errors the iterative solvers (both codes) run at",
    )  # fmt: skip
    ap.add_argument(
        "--frame-dt", type=float, default=0.0,
        help="ours steps the dam break in frames of this length [s], as the kitchen does (default: free)",
    )  # fmt: skip
    ap.add_argument(
        "--solvers", nargs="+", choices=SOLVERS, default=list(SOLVERS),
        help="the solvers both codes run (SPlisHSPlasH's namesakes)",
    )  # fmt: skip
    ap.add_argument(
        "--repeat", type=int, default=1,
        help="rounds of every run; a row gives its fastest (the least disturbed) and the slowest's time",
    )  # fmt: skip
    ap.add_argument(
        "--arch", choices=("cpu", "cuda"), default=os.environ.get("PANCAKE_FLUID_ARCH", "cpu"),
        help="ours' Taichi backend (SPlisHSPlasH runs on the CPU); default $PANCAKE_FLUID_ARCH or cpu",
    )  # fmt: skip
    ap.add_argument("--no-pour", action="store_true")
    ap.add_argument("--no-splash", action="store_true")
    ap.add_argument("--pour-radius", type=float, default=0.002, help="batter particle radius [m]")
    ap.add_argument("--pour-time", type=float, default=2.0)
    ap.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.repeat < 1:
        ap.error(f"--repeat: at least 1, got {a.repeat}")
    if a.worker:
        kind, *rest = a.worker
        if kind == "ours":
            res = worker_ours(rest[0], int(rest[1]), float(rest[2]), float(rest[3]), float(rest[4]))
        elif kind == "splash":
            res = worker_splash(rest[0], int(rest[1]), float(rest[2]), float(rest[3]))
        else:
            res = worker_pour(rest[0], float(rest[1]), float(rest[2]))
        print(json.dumps(res))
        return
    os.environ["PANCAKE_FLUID_ARCH"] = a.arch  # the workers' fluid.init_backend reads it
    preload = _gl_dispatch()
    counts = " and ".join(map(str, a.threads))
    print(f"# dam break, 1 m cube in a {BOX[0]} x {BOX[1]} x {BOX[2]} m box; threads {counts}")
    print(f"# machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start (shared)")
    print(f"# ours on {a.arch}; SPlisHSPlasH on the CPU")
    print("# threads bound to CPUs: ours' pool pinned (fluid.backend), SPlisHSPlasH's by OMP_PROC_BIND=true")
    print(
        f"# each row: the fastest of {a.repeat} round(s) (slowest: the slowest's wall s / s); the two codes'"
        " matching runs in turn"
    )
    print(
        "| solver                 |      n | wall s / s | slowest | particle-steps/s | max density err |"
        " mean compr. | substeps | front m | thr | load | steal |"
    )
    print(
        "|------------------------|--------|------------|---------|------------------|-----------------|"
        "-------------|----------|---------|-----|------|-------|"
    )
    for n in a.sizes:
        t_end = sim_window(n)
        results = _size_runs(
            n,
            t_end,
            a.tolerances,
            a.threads,
            a.solvers,
            None if a.no_splash else preload,
            a.frame_dt,
            a.repeat,
        )
        for name, res in results.items():
            print(_row(name, res))
            if res.get("arch") == "cpu" and res.get("threads", 1) > 1 and res.get("pinned") == []:
                print("|   (its thread pool was not pinned: fluid.backend found another thread layout) |")
        if not a.no_splash and preload is None:
            print("| SPlisHSPlasH           | skipped: libGLdispatch.so.0 not found by ldconfig")
        for line in _equal_accuracy(results, n, t_end):
            print(line)
    if a.no_pour:
        return
    print()
    print(
        f"# pour: 100 mL batter, 8 cm cup, r = {a.pour_radius * 1000:.1f} mm, {a.pour_time} s at {POUR_RATE_HZ} Hz"
    )
    for solver in ("wcsph", "pcisph", "dfsph"):
        res = _run(["pour", solver, str(a.pour_radius), str(a.pour_time)], a.threads[0])
        if "error" in res:
            print(f"pour {solver}: failed: {res['error']}")
            continue
        rtf = res["sim"] / res["wall"]
        print(
            f"pour {solver.upper()}: {res['n']} particles (spacing {1000 * res['spacing']:.1f} mm), "
            f"real-time factor {rtf:.2f}, {res['substeps']} substeps, {res['on_griddle']} on the griddle, "
            f"threads {_threads(res)}"
        )


if __name__ == "__main__":
    main()
