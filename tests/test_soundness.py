"""The planner's promise: continuous joint paths, singularities found between samples, threads,
and bad input as the package's error."""

import re
import threading

import numpy as np
import pytest

import cmms_drake
from cmms_drake import CmmsError, UnreachableError, trajectories
from cmms_drake.planning import plan
from cmms_drake.verification import check_plan
from paths import Line

#: A path on the far side of arm 1's base, where its wrist's atan2 angle passes +-pi.
BRANCH_CUT = dict(path_start=(-0.2, 0.3), path_end=(-0.2, -0.3))


def steps_explained(result, count=4000):
    """The largest joint step between dense samples over what the planned velocities explain."""
    times = np.linspace(0.0, result.traversal_time, count)
    q = np.array([result.positions.value(t).ravel() for t in times])
    v = np.array([result.velocities.value(t).ravel() for t in times])
    return np.abs(np.diff(q, axis=0)).max() / (np.abs(v).max() * (times[1] - times[0]))


@pytest.mark.parametrize("method", ["lpp", "old"])
def test_joint_paths_across_the_branch_cut_are_continuous(method):
    scenario = cmms_drake.paper_scenario("5.1", **BRANCH_CUT)
    q = cmms_drake.CmmsProblem(scenario).dynamics.joint_path.evaluate_many(np.linspace(0, 1, 1001)).q
    assert np.abs(np.diff(q, axis=0)).max() < 0.01  # rad per 1/1000 of the path
    result = plan(scenario, method, num_gridpoints=50)
    assert steps_explained(result) <= 1.01
    assert check_plan(result, 10).torque_ratio <= 1.01


def fold_path():
    """Arm 1's wrist (0.2 m left of the bar's centre) passes through its base at s = 0.3 / 0.7123."""
    return cmms_drake.paper_scenario("5.1", path_start=(0.2, -0.3), path_end=(0.2, 0.4123)), 0.3 / 0.7123


def test_a_fold_between_samples_is_found_at_its_s():
    scenario, s_fold = fold_path()
    with pytest.raises(UnreachableError, match=r"arm 1 folds or stretches .* at s = ([0-9.]+)") as error:
        cmms_drake.CmmsProblem(scenario)
    s = float(re.search(r"at s = ([0-9.e+-]+)", str(error.value)).group(1))
    assert s == pytest.approx(s_fold, abs=1e-6)


def test_threads_sharing_a_scenario_get_the_serial_results():
    scenario = cmms_drake.paper_scenario("5.2")
    points = [(s, sdot, method) for s in (0.1, 0.4, 0.8) for sdot in (0.5, 2.0, 3.5) for method in ("lpp", "old")]
    serial = []
    for s, sdot, method in points:
        try:
            serial.append(cmms_drake.acceleration_bounds(scenario, s, sdot, method))
        except cmms_drake.InfeasibleError as error:
            serial.append(type(error))
    plans = {method: plan(scenario, method, num_gridpoints=30).traversal_time for method in ("lpp", "old")}
    problem = cmms_drake.CmmsProblem(scenario)
    results, failures = {}, []

    def work(worker):
        try:
            for k in range(worker, len(points), 3):
                s, sdot, method = points[k]
                try:
                    results[k] = cmms_drake.acceleration_bounds(scenario, s, sdot, method)
                except cmms_drake.InfeasibleError as error:
                    results[k] = type(error)
            for method in ("lpp", "old"):
                results[(worker, method)] = plan(scenario, method, num_gridpoints=30, problem=problem).traversal_time
        except Exception as error:  # noqa: BLE001 (the test reports any)
            failures.append(error)

    threads = [threading.Thread(target=work, args=(worker,)) for worker in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not failures
    assert [results[k] for k in range(len(points))] == serial
    for worker in range(3):
        for method in ("lpp", "old"):
            assert results[(worker, method)] == plans[method]


def test_mismatched_objects_are_refused():
    a, b = cmms_drake.paper_scenario("5.1"), cmms_drake.paper_scenario("5.3")
    with pytest.raises(CmmsError, match="prepared for another system"):
        plan(a, "old", num_gridpoints=20, problem=cmms_drake.CmmsProblem(b))
    with pytest.raises(CmmsError, match="either path= or problem="):
        plan(a, "old", num_gridpoints=20, problem=cmms_drake.CmmsProblem(a),
             path=cmms_drake.StraightLinePath((0.35, 1.0), (0.6, 1.3)))
    result_b = plan(b, "old", num_gridpoints=20)
    with pytest.raises(CmmsError, match="plan of another system"):
        cmms_drake.build_simulation(a, result_b)


@pytest.mark.parametrize("overrides, message", [
    ({"object_mass": "2"}, "object_mass must be numbers"), ({"object_mass": True}, "not bools"),
    ({"torque_limits": ((True, 80, 50), (100, 80, 50))}, "not bools"),
    ({"path_end": (np.nan, 1.4)}, "non-finite"), ({"velocity_limits": ((1, 1, 1), (1, 1, -1))}, "positive")])
def test_scenario_values_of_the_wrong_type_are_refused(overrides, message):
    with pytest.raises(CmmsError, match=message):
        cmms_drake.paper_scenario("5.1", **overrides)


@pytest.mark.parametrize("s", [True, "0.5", np.nan])
def test_path_parameters_must_be_numbers(s):
    with pytest.raises(CmmsError, match="path parameter s must"):
        cmms_drake.acceleration_bounds(cmms_drake.paper_scenario("5.1"), s, 1.0, "lpp")


class Broken(cmms_drake.ObjectPath):
    """A user's path that goes wrong at some s: NaN, a wrong shape, or an exception."""

    def __init__(self, fault):
        self.fault = fault

    def evaluate_many(self, s):
        s = np.asarray(s, dtype=float)
        m = s.size
        p = np.column_stack([0.35 + 0.3 * s, 1.0 + 0.4 * s])
        if self.fault == "raise" and np.any(s > 0.5):
            raise IndexError("index 3 is out of bounds")
        if self.fault == "nan":
            p[s > 0.5] = np.nan
        dp = np.tile([0.3, 0.4], (m, 1)) if self.fault != "shape" else np.zeros((m, 3))
        return cmms_drake.PathPoint(p, dp, np.zeros((m, 2)), np.zeros(m), np.zeros(m), np.zeros(m))


@pytest.mark.parametrize("fault, message", [("nan", "Broken.evaluate_many: p is not finite at s = 0.5"),
                                            ("shape", "dp must have shape"),
                                            ("raise", "Broken.evaluate_many failed: IndexError")])
def test_a_broken_user_path_is_the_package_error(fault, message):
    with pytest.raises(CmmsError, match=message):
        plan(cmms_drake.paper_scenario("5.1"), "old", num_gridpoints=20, path=Broken(fault))


@pytest.mark.parametrize("options, message", [
    ({"html_path": "/no/such/folder/x.html"}, "existing folder"), ({"html_path": True}, "file path"),
    ({"hold": np.inf}, "hold must be"), ({"time_step": 0.5}, "too coarse"), ({"kp": np.nan}, "kp must be"),
    ({"kd": "x"}, "kd must be"), ({"gains": 1}, "unknown simulate option")])
def test_simulate_checks_its_arguments_before_simulating(options, message, tmp_path):
    from conftest import plan_for
    options = {key: (str(tmp_path) if value == "DIR" else value) for key, value in options.items()}
    with pytest.raises(CmmsError, match=message):
        cmms_drake.simulate(plan_for("5.1", "old"), **options)
    with pytest.raises(CmmsError, match="existing folder"):
        cmms_drake.simulate(plan_for("5.1", "old"), html_path=str(tmp_path))


def test_a_corner_in_the_path_is_refused_at_its_s():
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.trajectories import PiecewisePose
    poses = [RigidTransform(RotationMatrix.MakeYRotation(-angle), [x, 0.0, z])
             for angle, x, z in ((0.0, 0.35, 1.0), (0.3, 0.45, 1.1), (0.0, 0.65, 1.4))]
    corner = cmms_drake.PiecewisePosePath(PiecewisePose.MakeLinear([0.0, 1.0, 3.0], poses))  # a break at s = 1/3
    with pytest.raises(CmmsError, match=r"velocity V = \[w; p'\] jumps .* at s = 0.33333"):
        plan(cmms_drake.paper_scenario("5.1"), "old", num_gridpoints=20, path=corner)


def test_smooth_paths_have_no_corners():
    arc = cmms_drake.PiecewisePosePath.from_trajectories
    from pydrake.trajectories import PiecewisePolynomial, PiecewiseQuaternionSlerp
    from pydrake.math import RotationMatrix
    position = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [0.0, 0.5, 1.0], np.array([[0.35, 0.5, 0.65], [0.0, 0.0, 0.0], [1.0, 1.25, 1.4]]), np.zeros(3), np.zeros(3))
    orientation = PiecewiseQuaternionSlerp([0.0, 1.0], [RotationMatrix(), RotationMatrix.MakeYRotation(-0.2)])
    result = plan(cmms_drake.paper_scenario("5.1"), "old", num_gridpoints=30, path=arc(position, orientation))
    assert result.traversal_time > 0


@pytest.mark.parametrize("method", ["lpp", "old"])
def test_a_path_passing_a_millimetre_from_a_fold_is_planned_within_its_limits(method):
    # Arm 1's wrist passes 1 mm from its base: q' and q'' bend sharply within a stage there, so
    # plan() checks such stages densely and halves those past the tolerance.
    scenario = cmms_drake.paper_scenario("5.1", path_start=(0.201, -0.3), path_end=(0.201, 0.4123))
    result = plan(scenario, method, num_gridpoints=100)
    assert result.refinements >= 1
    assert check_plan(result, 10).torque_ratio <= 1.01


@pytest.mark.parametrize("method", ["lpp", "old"])
def test_limits_so_loose_that_speeds_leave_the_cap_are_refused_alike(method):
    scenario = cmms_drake.paper_scenario("5.1", torque_limits=((1e12,) * 3,) * 2)
    with pytest.raises(CmmsError, match="the limits allow path speeds of .* and more"):
        plan(scenario, method, num_gridpoints=30)


def test_huge_speeds_are_refused_not_overflowed():
    with pytest.raises(CmmsError, match="path speed sdot must be at most 1e\\+100"):
        cmms_drake.acceleration_bounds(cmms_drake.paper_scenario("5.1"), 0.5, 1e200)


@pytest.mark.parametrize("short", [1e-8, 1e-12])
def test_paths_ending_just_short_of_full_stretch_are_refused_with_how_close(short):
    scenario = cmms_drake.paper_scenario("5.1", base_positions=((0.3, 0.6), (0.7, 0.0)), path_start=(0.5, 1.5),
                                         path_end=(0.5, 2.0 - short))
    for method in ("lpp", "old"):
        with pytest.raises(UnreachableError, match=r"arm 2 comes within \|sin q2\| = .* of a fold or full stretch"):
            plan(scenario, method, num_gridpoints=40)


def test_where_old_plans_lpp_does_not_call_the_path_infeasible():
    # 1e-6 m short of arm 2's full stretch: OLD plans it; LPP either plans it too or says its LPs
    # lost precision, never that the path cannot be traversed.
    scenario = cmms_drake.paper_scenario("5.1", base_positions=((0.3, 0.6), (0.7, 0.0)), path_start=(0.5, 1.5),
                                         path_end=(0.5, 2.0 - 1e-6))
    old = plan(scenario, "old", num_gridpoints=60)
    assert check_plan(old, 10).torque_ratio <= 1.01
    try:
        lpp = plan(scenario, "lpp", num_gridpoints=60)
    except cmms_drake.InfeasibleError:
        pytest.fail("LPP called a path infeasible that OLD, its restriction, plans")
    except CmmsError as error:
        assert "lost precision" in str(error)
    else:
        assert lpp.traversal_time <= old.traversal_time * (1 + 1e-6)


def test_wrench_samples_are_added_where_the_dynamics_curve_between_them(monkeypatch):
    """Ending near full stretch, the arms' terms curve within milliseconds: wrenches linear
    between the plan's own samples passed the torque limits by 1.8 % there (check_plan), so the
    plan adds samples there until they stay within them (and not for the torques' resolution,
    which is left out here)."""
    monkeypatch.setattr(trajectories, "TORQUE_RESOLUTION", np.inf)
    system = cmms_drake.paper_scenario("5.1")
    result = plan(system, "lpp", "reachability", 10, path=Line([0.35, 1.0], [1.5810252965930788, 1.4327836997153471]))
    (times, *_), *_ = result._sample_wrenches
    assert result._samples[0].size < times.size < 2 * result._samples[0].size
    assert check_plan(result, 10).torque_ratio <= 1.0 + 1e-3  # (1.0176 without the added samples)
