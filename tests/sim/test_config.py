"""Kitchen configuration: validation on creation and the JSON round trip."""

from __future__ import annotations

import pytest

from sim.config import (
    ControllerConfig,
    CookingConfig,
    GraspConfig,
    KitchenConfig,
    PhaseSelect,
    SceneConfig,
    SpatulaConfig,
)


def test_round_trip_through_json_data():
    cfg = KitchenConfig(phase=PhaseSelect.FLIP, spatula=SpatulaConfig(rest_angle=0.3))
    again = KitchenConfig.from_dict(cfg.to_dict())
    assert again == cfg
    assert again.to_dict()["phase"] == "flip"


@pytest.mark.parametrize(
    "make",
    [
        lambda: KitchenConfig(phase="stir"),
        lambda: KitchenConfig(steps_per_command=0),
        lambda: KitchenConfig(hand_start_quat=(2.0, 0.0, 0.0, 0.0)),
        lambda: SceneConfig(griddle_size=(0.3, -0.1)),
        lambda: SceneConfig(workspace_lo=(0.0, 0.0, 0.5), workspace_hi=(1.0, 1.0, 0.4)),
        lambda: ControllerConfig(pos_frequency=100.0),
        lambda: GraspConfig(attach_grip=0.2, release_grip=0.3),
        lambda: SpatulaConfig(blade_thickness_edge=0.01),
        lambda: CookingConfig(min_diameter=0.2, max_diameter=0.1),
    ],
)
def test_bad_values_raise(make):
    with pytest.raises(ValueError):
        make()


def test_unknown_keys_are_rejected():
    data = KitchenConfig().to_dict()
    data["hand"]["fingers"] = 5
    with pytest.raises(ValueError, match="fingers"):
        KitchenConfig.from_dict(data)
