"""How human the scripted players' trajectories look: speed profiles, jerk, tremor, and a plot.

Plays a few flip episodes per style (headless, recorded at 60 Hz) and prints, per style, the hand's
peak speed, the largest jerk of the commanded target and of the hand, the largest step between
frames (no teleports), and the share of the target's high-passed motion that lies in the 8-12 Hz
tremor band; writes a plot of the trajectories and their speed profiles.

    python benchmarks/players_motion.py --episodes 2 --out players_motion.png
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim.episode import FRAME_RATE_HZ, MemorySink, frame_arrays
from sim.players.session import play_scripted_episode
from sim.players.styles import STYLES


def derivatives(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity, acceleration and jerk (finite differences) of positions ``x`` (n, 3) m."""
    v = np.diff(x, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    return v, a, np.diff(a, axis=0) / dt


def tremor_share(target: np.ndarray, dt: float) -> float:
    """Fraction of the target's motion above 4 Hz that lies in 8-12 Hz (the commanded tremor)."""
    detrended = target - np.apply_along_axis(
        lambda c: np.convolve(c, np.ones(15) / 15, mode="same"), 0, target
    )
    power = (np.abs(np.fft.rfft(detrended[20:-20], axis=0)) ** 2).sum(axis=1)
    freqs = np.fft.rfftfreq(len(detrended) - 40, dt)
    high = power[freqs > 4.0].sum()
    return float(power[(freqs >= 8.0) & (freqs <= 12.0)].sum() / high) if high > 0 else 0.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=2, help="flip episodes per style")
    ap.add_argument("--out", default="players_motion.png")
    args = ap.parse_args()
    dt = 1.0 / FRAME_RATE_HZ
    fig, (ax_xy, ax_speed) = plt.subplots(1, 2, figsize=(12, 4.5))
    print(
        f"{'style':9} {'peak speed m/s':>15} {'max jerk target':>16} {'max jerk hand':>14} {'max step mm':>12} {'tremor share':>13}"
    )
    for style in STYLES:
        peaks, jerk_t, jerk_h, steps, shares = [], [], [], [], []
        for i in range(args.episodes):
            sink = MemorySink()
            play_scripted_episode(sink, "flip", style, seed=1000 + i)
            a = frame_arrays(sink.table())
            hand, target = a["hand_pos"], a["target_pos"]
            v, _, j = derivatives(hand, dt)
            _, _, jt = derivatives(target, dt)
            speed = np.linalg.norm(v, axis=1)
            peaks.append(speed.max())
            jerk_h.append(np.linalg.norm(j, axis=1).max())
            jerk_t.append(np.linalg.norm(jt, axis=1).max())
            steps.append(1000 * np.linalg.norm(np.diff(hand, axis=0), axis=1).max())
            shares.append(tremor_share(target, dt))
            if i == 0:
                ax_xy.plot(hand[:, 0], hand[:, 1], label=style)
                ax_speed.plot(a["t"][1:], speed, label=style, linewidth=0.8)
        print(
            f"{style:9} {np.mean(peaks):15.2f} {np.max(jerk_t):16.0f} {np.max(jerk_h):14.0f} "
            f"{np.max(steps):12.1f} {np.mean(shares):13.2f}"
        )
    ax_xy.set(xlabel="x (m)", ylabel="y (m)", title="hand path, one flip per style", aspect="equal")
    ax_speed.set(xlabel="t (s)", ylabel="hand speed (m/s)", title="speed profiles: bell-shaped moves")
    ax_xy.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}; jerk in m/s^3")


if __name__ == "__main__":
    main()
