"""Two real UR5 arms (example-robot-data) carrying a box along a spatial path with a rotation."""

import functools

import numpy as np
import pytest

import cmms_drake
from cmms_drake.drake_toppra import DrakeToppraBaseline
from cmms_drake.planning import plan
from cmms_drake.simulation import simulate
from cmms_drake.verification import check_plan
from test_simulation import render

pytest.importorskip("cmeel", reason="the robots extra (example-robot-data) is not installed")
GRID = np.linspace(0.0, 1.0, 101)


@functools.lru_cache(maxsize=None)
def ur5():
    return cmms_drake.CmmsProblem(cmms_drake.ur5_pair(velocity_limits=None))


@functools.lru_cache(maxsize=None)
def ur5_plan(method, alpha=None):
    options = {} if alpha is None else {"alpha": alpha}
    return plan(ur5().system, method, gridpoints=GRID, problem=ur5(), **options)


def test_the_urdf_limits_are_read():
    problem = cmms_drake.CmmsProblem(cmms_drake.ur5_pair())
    np.testing.assert_allclose(problem.torque_limits, [150, 150, 150, 28, 28, 28] * 2)
    np.testing.assert_allclose(problem.limits.velocity, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2] * 2)
    assert np.isinf(ur5().limits.velocity).all()  # velocity_limits=None drops them


def test_grasps_close_along_the_spatial_path():
    dynamics = ur5().dynamics
    plant, model = dynamics.plant, dynamics.model
    context = plant.CreateDefaultContext()
    for s in np.linspace(0.0, 1.0, 6):
        c = dynamics.evaluate(s)
        for arm, instance in enumerate(model.arms):
            plant.SetPositions(context, instance, c.q[c.slices[arm]])
        X_WO = dynamics.pose_path.pose(s)
        for arm, tip in enumerate(model.tips):
            held = tip.CalcPoseInWorld(context) @ ur5().system.arms[arm].grasp
            np.testing.assert_allclose(held.GetAsMatrix4(), X_WO.GetAsMatrix4(), atol=1e-10)
        # The object turns by -0.4 s about (1, 0, 1)/sqrt(2).
        angle = X_WO.rotation().ToAngleAxis()
        assert abs(angle.angle()) == pytest.approx(0.4 * s, abs=1e-12)


def test_arm_a_carrying_everything_equals_drake_toppra():
    drake = DrakeToppraBaseline(ur5().system, (1.0, 0.0), ur5()).solve(GRID)
    ours = plan(ur5().system, "fixed", alpha=(1.0, 0.0), gridpoints=GRID, problem=ur5(), torque_tolerance=None)
    assert ours.traversal_time == pytest.approx(drake.traversal_time, rel=5e-3)


def test_sharing_the_load_is_faster():
    lpp = ur5_plan("lpp").traversal_time
    equal = ur5_plan("fixed", 0.5).traversal_time
    alone = ur5_plan("fixed", (1.0, 0.0)).traversal_time
    old = ur5_plan("old").traversal_time
    assert lpp <= old <= equal <= alone


@pytest.mark.parametrize("method, alpha", [("lpp", None), ("old", None), ("fixed", 0.5), ("fixed", (1.0, 0.0))])
def test_ur5_plans_hold_their_limits_by_inverse_dynamics(method, alpha):
    check = check_plan(ur5_plan(method, alpha), 10)
    assert check.torque_ratio <= 1.0 + 1e-2
    assert check.wrench_error < 1e-8


def test_the_closed_chain_tracks_the_plan_and_renders(tmp_path):
    html = tmp_path / "ur5_pair.html"
    # The LPP plan is 0.16 s long and drives the wrists at their limits: at 1 ms steps the
    # compliant welds lag by 4.6 mm, at 0.5 ms by 1.3 mm (measured).
    run = simulate(ur5_plan("lpp"), html_path=str(html), time_step=5e-4)
    assert run.max_tracking_error < 5e-3
    assert run.final_error < 1e-3
    image = render(html, tmp_path)
    red = (image[..., 0] - image[..., 2] > 0.4).mean()            # the box
    # The arms: bright neutral grey meshes (Meshcat's background is a bluish grey).
    light = ((np.abs(image[..., 2] - image[..., 0]) < 0.01) & (image.min(axis=-1) > 0.8)).mean()
    assert red > 0.0002 and light > 0.001, (red, light)
