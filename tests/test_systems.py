"""CmmsPlanner alone in a diagram, logged against the Plan's trajectories."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, VectorLogSink

from cmms_drake import CmmsError, StraightLinePath
from cmms_drake.systems import CmmsPlanner
from conftest import plan_for, problem_for

PORTS = {"desired_state": 12, "feedforward_torque": 6, "load_share": 1, "path_state": 2}


def run(planner, duration, path=None):
    builder = DiagramBuilder()
    builder.AddSystem(planner)
    logs = {}
    for name, size in PORTS.items():
        logs[name] = builder.AddSystem(VectorLogSink(size, publish_period=0.005))
        builder.Connect(planner.GetOutputPort(name), logs[name].get_input_port())
    if path is not None:
        source = builder.AddSystem(ConstantValueSource(AbstractValue.Make(path)))
        builder.Connect(source.get_output_port(), planner.GetInputPort("object_path"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    return {name: log.FindLog(context) for name, log in logs.items()}, \
        planner.GetMyContextFromRoot(context)


def test_ports_are_declared_with_sizes():
    planner = CmmsPlanner(problem_for("5.1").scenario, plan=plan_for("5.1", "old"))
    for name, size in PORTS.items():
        assert planner.GetOutputPort(name).size() == size
    assert planner.GetOutputPort("desired_object_pose").get_name() == "desired_object_pose"
    assert planner.GetInputPort("object_path").get_name() == "object_path"


@pytest.mark.parametrize("method", ["old", "lpp"])
def test_logged_outputs_follow_the_plan(method):
    plan = plan_for("5.1", method)
    planner = CmmsPlanner(plan.scenario, plan=plan)
    logs, _ = run(planner, plan.traversal_time)
    times = logs["desired_state"].sample_times()
    assert times.size > 20
    for k, t in enumerate(times):
        np.testing.assert_allclose(logs["desired_state"].data()[:6, k], plan.positions.value(t).ravel(), atol=1e-12)
        np.testing.assert_allclose(logs["desired_state"].data()[6:, k], plan.velocities.value(t).ravel(), atol=1e-12)
        np.testing.assert_allclose(logs["feedforward_torque"].data()[:, k], plan.torques.value(t).ravel(), atol=1e-9)
        assert logs["path_state"].data()[0, k] == pytest.approx(plan.s_trajectory.value(t)[0, 0])
        share = logs["load_share"].data()[0, k]
        if method == "old":
            assert share == pytest.approx(plan.alpha_at(t)) and 0.0 <= share <= 1.0
        else:  # arm 1's force along the required force, over its square: sums to 1 with arm 2's
            F = plan.wrenches.value(t).reshape(2, 6)[:, 3:]
            total = F.sum(axis=0)
            assert share == pytest.approx(F[0] @ total / (total @ total))
            assert share + F[1] @ total / (total @ total) == pytest.approx(1.0)


def test_holds_the_bar_after_the_plan():
    plan = plan_for("5.1", "old")
    planner = CmmsPlanner(plan.scenario, plan=plan)
    logs, _ = run(planner, plan.traversal_time + 0.05)
    last = logs["desired_state"].data()[:, -1]
    np.testing.assert_allclose(last[6:], 0.0)
    final = plan.problem.dynamics.evaluate(1.0)
    np.testing.assert_allclose(last[:6], final.q.ravel(), atol=1e-12)
    # The hold torque is the static one: gravity of arms and bar with the last load split.
    hold = logs["feedforward_torque"].data()[:, -1]
    P = final.required_wrench(0.0, 0.0)
    alpha = plan.alpha[-1]
    expected = final.arm_torques(0.0, 0.0, np.array([alpha * P, (1 - alpha) * P]))
    np.testing.assert_allclose(hold, expected.ravel(), atol=1e-9)


def test_plans_along_a_path_given_on_the_input_port():
    scenario = problem_for("5.1").scenario
    planner = CmmsPlanner(scenario, method="old", num_gridpoints=40)
    default_time = planner.get_plan().traversal_time
    path = StraightLinePath((0.35, 1.0), (0.45, 1.25))
    logs, context = run(planner, 0.01, path)
    replanned = planner.get_plan(context)
    assert replanned.traversal_time < default_time  # a shorter path
    pose = planner.GetOutputPort("desired_object_pose").Eval(context)
    s = logs["path_state"].data()[0, -1]
    np.testing.assert_allclose(pose.translation(), [0.35 + 0.1 * s, 0.0, 1.0 + 0.25 * s], atol=1e-9)


def test_a_wrong_object_on_the_path_port_is_the_package_error():
    planner = CmmsPlanner(problem_for("5.1").scenario, method="old", num_gridpoints=30)
    with pytest.raises(CmmsError, match="path must be a cmms_drake.ObjectPath or PosePath, got dict"):
        run(planner, 0.01, {"start": (0.35, 1.0)})


def test_ports_are_sized_by_the_system():
    from cmms_drake import three_planar_arms
    planner = CmmsPlanner(three_planar_arms(), num_gridpoints=30)
    sizes = {name: planner.GetOutputPort(name).size() for name in PORTS}
    assert sizes == {"desired_state": 18, "feedforward_torque": 9, "load_share": 2, "path_state": 2}


def test_a_plan_of_another_system_is_refused():
    with pytest.raises(CmmsError, match="plan of another system"):
        CmmsPlanner(problem_for("5.3").scenario, plan=plan_for("5.1", "old"))
