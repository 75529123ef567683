"""Bad input gives clear errors or clamping, never a physics explosion; a blow-up aborts the episode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.config import GripPolicy, KitchenConfig, PhaseSelect
from sim.episode import EventKind, FailureKind, Outcome
from sim.kitchen import Command, Kitchen


@pytest.mark.parametrize(
    "command,match",
    [
        (Command((math.nan, 0.0, 0.2)), "not finite"),
        (Command((0.0, math.inf, 0.2)), "not finite"),
        (Command((0.0, 0.0, 0.2), (0.0, 0.0, 0.0, 0.0)), "zero length"),
        (Command((0.0, 0.0, 0.2), (1.0, math.nan, 0.0, 0.0)), "not finite"),
        (Command((0.0, 0.0)), "3 numbers"),
        (Command((0.0, 0.0, 0.2), grip="closed"), "grip"),
    ],
)
def test_bad_commands_raise_value_error(flip_kitchen, command, match):
    flip_kitchen.reset(0)
    with pytest.raises(ValueError, match=match):
        flip_kitchen.step(command)
    # The kitchen is untouched and still steps.
    assert flip_kitchen.step(Command((0.0, 0.0, 0.25))).state.t > 0


def test_far_target_is_clamped_with_one_event(flip_kitchen):
    flip_kitchen.reset(0)
    far = Command((5.0, -3.0, 9.0))
    results = [flip_kitchen.step(far) for _ in range(30)]
    clamps = [e for r in results for e in r.events if e.kind is EventKind.TARGET_CLAMPED]
    assert len(clamps) == 1
    hi = np.array(flip_kitchen.config.scene.workspace_hi)
    lo = np.array(flip_kitchen.config.scene.workspace_lo)
    assert np.allclose(clamps[0].data["clamped"], np.clip([5.0, -3.0, 9.0], lo, hi))
    st = results[-1].state
    assert np.all(st.target_pos <= hi) and np.all(np.isfinite(st.hand_pos))
    assert np.linalg.norm(st.hand_pos - st.target_pos) < 0.2  # on its way, not exploded
    # Coming back inside and going out again clamps (and reports) again.
    flip_kitchen.step(Command((0.0, 0.0, 0.2)))
    again = flip_kitchen.step(far)
    assert any(e.kind is EventKind.TARGET_CLAMPED for e in again.events)


def test_grip_outside_range_is_clamped_or_refused():
    kitchen = Kitchen(KitchenConfig(phase=PhaseSelect.FLIP))
    kitchen.reset(0)
    assert kitchen.step(Command((0.0, 0.0, 0.25), grip=1.7)).state.grip == 1.0
    assert kitchen.step(Command((0.0, 0.0, 0.25), grip=-3.0)).state.grip == 0.0
    strict = Kitchen(KitchenConfig(phase=PhaseSelect.FLIP, grip_policy=GripPolicy.ERROR))
    strict.reset(0)
    with pytest.raises(ValueError, match=r"outside \[0, 1\]"):
        strict.step(Command((0.0, 0.0, 0.25), grip=1.7))
    kitchen.close()
    strict.close()


def test_non_finite_body_state_aborts_the_episode(flip_kitchen):
    flip_kitchen.reset(0)
    flip_kitchen.step(Command((0.0, 0.0, 0.25)))
    flip_kitchen.client.resetBaseVelocity(flip_kitchen.pancake.body, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0))
    r = flip_kitchen.step(Command((0.0, 0.0, 0.25)))
    assert r.done and r.state.aborted
    assert "pancake" in r.state.abort_reason
    errors = [e for e in r.events if e.kind is EventKind.PHYSICS_ERROR]
    assert errors and "pancake" in errors[0].data["reason"]
    (result,) = flip_kitchen.judge()
    assert result.outcome is Outcome.FAILED and result.failure is FailureKind.ABORTED
    with pytest.raises(RuntimeError, match="over"):
        flip_kitchen.step(Command((0.0, 0.0, 0.25)))


def test_step_before_reset_and_bad_seed():
    kitchen = Kitchen(KitchenConfig(phase=PhaseSelect.FLIP))
    with pytest.raises(RuntimeError, match="reset"):
        kitchen.step(Command((0.0, 0.0, 0.2)))
    with pytest.raises(ValueError, match="seed"):
        kitchen.reset(-1)
