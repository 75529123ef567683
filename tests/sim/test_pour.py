"""The pour on the real engines (pybullet + the SPH batter of fluid/): slow, a few minutes each.

One scripted pour per fixture: the motion only moves the hand; the batter's fall, the spill and the
pancake's size come from the physics.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.config import KitchenConfig, PhaseSelect
from sim.episode import EventKind, FailureKind, HeldObject, Outcome
from sim.kitchen import Kitchen
from sim.motions import CUP_GRASP_QUAT, play_pour

fluid = pytest.importorskip("fluid")
if not hasattr(fluid, "FluidWorld"):
    pytest.skip("fluid/ (the SPH solver, issue 3) has not landed", allow_module_level=True)

pytestmark = pytest.mark.slow


def pour_config() -> KitchenConfig:
    """A pour whose hand starts behind the cup, already turned to take it (less batter time to
    simulate)."""
    cup = KitchenConfig().cup
    start = (cup.position[0] - 0.03, cup.position[1] - 0.11, 0.17)
    return KitchenConfig(phase=PhaseSelect.POUR, hand_start=start, hand_start_quat=tuple(CUP_GRASP_QUAT))


def pour(spot, height, cook_wait):
    kitchen = Kitchen(pour_config())
    loads = []
    original = kitchen.step

    def spy(cmd):
        r = original(cmd)
        if r.state.held is HeldObject.CUP:
            loads.append((r.state.t, r.state.cup_load, r.state.fluid_in_cup))
        return r

    kitchen.step = spy
    (result,) = play_pour(kitchen, spot, height, seed=0, cook_wait=cook_wait, tilt_time=0.9, hold=1.0)
    return kitchen, result, np.array(loads)


@pytest.fixture(scope="module")
def good_pour():
    kitchen, result, loads = pour((0.0, 0.0), 0.1, cook_wait=4.0)
    yield kitchen, result, loads
    kitchen.close()


@pytest.fixture(scope="module")
def off_griddle_pour():
    kitchen, result, loads = pour((0.3, 0.0), 0.1, cook_wait=1.0)
    yield kitchen, result, loads
    kitchen.close()


@pytest.fixture(scope="module")
def high_pour():
    kitchen, result, loads = pour((0.0, 0.0), 0.35, cook_wait=2.0)
    yield kitchen, result, loads
    kitchen.close()


def test_good_pour_forms_a_pancake_of_the_expected_size(good_pour):
    kitchen, result, _ = good_pour
    assert result.outcome is Outcome.OK, result
    formed = next(e for e in kitchen.events if e.kind is EventKind.PANCAKE_FORMED)
    cfg = kitchen.config.cooking
    assert cfg.min_diameter <= formed.data["diameter"] <= cfg.max_diameter
    assert formed.data["blobs"] == 1
    # Its volume is the batter's that landed (particles x particle volume), its thickness follows.
    st = kitchen.state
    # the cup is empty but for a few drops clinging to it
    assert st.pancake_present and st.fluid_in_cup <= 0.02 * st.fluid_total
    assert formed.data["particles"] > 0.8 * st.fluid_total
    assert kitchen.pancake.shape.volume() == pytest.approx(formed.data["volume"], rel=0.02)
    assert abs(st.pancake_pos[0]) < 0.08 and abs(st.pancake_pos[1]) < 0.08  # under the spout, on the griddle
    kinds = [e.kind for e in kitchen.events]
    assert kinds.index(EventKind.CUP_GRASPED) < kinds.index(EventKind.BATTER_ON_GRIDDLE)


def test_cup_weight_falls_as_it_empties(good_pour):
    _, _, loads = good_pour
    full = loads[loads[:, 2] > 0.9 * loads[:, 2].max()]
    empty = loads[loads[:, 2] <= 0.02 * loads[:, 2].max()]  # empty but for a few clinging drops
    assert len(full) and len(empty)
    batter_weight = np.median(full[:, 1]) - np.median(empty[:, 1])
    # The measured load drops by about the batter's weight (cup 0.12 kg, batter ~0.05 kg).
    assert batter_weight > 0.25
    assert np.median(empty[:, 1]) == pytest.approx(0.12 * 9.81, rel=0.1)


def test_pouring_off_the_griddle_spills_and_misses(off_griddle_pour):
    kitchen, result, _ = off_griddle_pour
    assert result.failure is FailureKind.MISSED_GRIDDLE, result
    st = kitchen.state
    assert st.fluid_spilled > 0.5 * st.fluid_total
    assert EventKind.BATTER_SPILLED in [e.kind for e in kitchen.events]
    assert not st.pancake_present


def test_pouring_from_too_high_splashes_and_fails(high_pour):
    """Batter falling 35 cm lands at ~2.6 m/s and splashes past the griddle's edge: the physics, not
    the script, makes it a failed pour (which failure depends on how far the splash carries)."""
    kitchen, result, _ = high_pour
    assert result.outcome is Outcome.FAILED, result
    splashed = (FailureKind.MISSED_GRIDDLE, FailureKind.SPILLED, FailureKind.TORN, FailureKind.TOO_MUCH)
    assert result.failure in splashed, result
    assert EventKind.PHYSICS_ERROR not in [e.kind for e in kitchen.events]
    formed = [e for e in kitchen.events if e.kind is EventKind.PANCAKE_FORMED]
    wide = bool(formed) and formed[0].data["diameter"] > kitchen.config.cooking.max_diameter
    assert kitchen.state.fluid_spilled > 0 or wide  # the batter went past the griddle or spread too wide


def test_a_pour_replayed_from_its_commands_is_the_same_pour_frame_for_frame():
    """The same seed and command stream give the same pour: the fluid runs on one thread unless told
    otherwise (several threads add floats in the order they finish)."""
    kitchen = Kitchen(pour_config())
    commands, first = [], []
    original = kitchen.step

    def reading(state):
        return (*state.cup_pos, state.fluid_in_cup, state.fluid_on_griddle, state.fluid_spilled)

    def record(cmd):
        r = original(cmd)
        commands.append(cmd)
        first.append(reading(r.state))
        return r

    kitchen.step = record
    try:
        play_pour(kitchen, (0.0, 0.0), 0.1, seed=3, cook_wait=0.5, tilt_time=0.6, hold=0.4)
        del kitchen.step
        assert max(f[4] for f in first) > 0, "some batter must reach the griddle"
        particles = kitchen.batter.positions().copy()
        kitchen.reset(3)
        again = [reading(r.state) for r in kitchen.run(commands)]
        assert np.array_equal(np.array(first), np.array(again))
        assert np.array_equal(kitchen.batter.positions(), particles)
    finally:
        kitchen.close()
