import dataclasses
import math

import numpy as np
import pytest

from cmms_drake import CmmsError, Scenario, paper_scenario


def test_paper_cases():
    s51, s52, s53 = (paper_scenario(case) for case in ("5.1", "5.2", "5.3"))
    assert s51.internal_force_limits is None and s53.internal_force_limits is None
    assert s52.internal_force_limits == (10.0, 10.0)
    assert s51.torque_limits == ((100.0, 80.0, 50.0), (100.0, 80.0, 50.0))
    assert s53.torque_limits == ((100.0, 80.0, 50.0), (70.0, 50.0, 30.0))
    for scenario in (s51, s52, s53):
        assert scenario.internal_forces == (0.0, 0.0, 0.0)
        assert scenario.object_mass == 2.0
        assert scenario.path_start == (0.35, 1.0) and scenario.path_end == (0.65, 1.4)
        assert scenario.base_positions == ((0.0, 0.0), (0.7, 0.0))
        assert scenario.tip_angles == (0.0, math.pi)


def test_overrides_are_frozen_and_hashable():
    scenario = paper_scenario("5.1", torque_limits=np.array([[1, 2, 3], [4, 5, 6]]),
                              path_end=[0.6, 1.3], object_mass=3, internal_force_limits=[5, 6],
                              grasp_separation=0.3)
    assert scenario.torque_limits == ((1.0, 2.0, 3.0), (4.0, 5.0, 6.0))
    assert scenario.path_end == (0.6, 1.3)
    assert scenario.internal_force_limits == (5.0, 6.0)
    hash(scenario)
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.object_mass = 1.0


@pytest.mark.parametrize("case, overrides, message", [
    ("5.4", {}, "unknown paper case"),
    ("5.1", {"mass": 1.0}, "unknown scenario override"),
    ("5.1", {"torque_limits": ((100, 0, 50), (100, 80, 50))}, "arm 1 joint 2 is 0.0 Nm"),
    ("5.1", {"torque_limits": ((100, 80, 50), (100, 80, -5))}, "arm 2 joint 3 is -5.0 Nm"),
    ("5.1", {"torque_limits": ((100, 80), (100, 80))}, "shape (2, 3)"),
    ("5.1", {"object_mass": float("nan")}, "object_mass has a non-finite"),
    ("5.1", {"object_mass": -1.0}, "object_mass must be positive"),
    ("5.1", {"path_end": (float("nan"), 1.0)}, "path_end has a non-finite entry at index (0,)"),
    ("5.1", {"path_end": (0.35, 1.0)}, "no length"),
    ("5.1", {"internal_force_limits": (-1.0, 10.0)}, "non-negative"),
    ("5.1", {"contact": "sticky"}, "contact must be one of"),
])
def test_bad_scenarios_raise_package_error(case, overrides, message):
    with pytest.raises(CmmsError, match=message.replace("(", r"\(").replace(")", r"\)")):
        paper_scenario(case, **overrides)


def test_error_is_value_error():
    with pytest.raises(ValueError):
        Scenario(object_mass=0.0)
