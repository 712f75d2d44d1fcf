"""Soft point contact (eq. 3) in planning: LPP only, against an LP written out by hand."""

import numpy as np
import pytest
from scipy.optimize import linprog

import cmms_drake
from cmms_drake.planning import plan
from cmms_drake.verification import check_plan


def hand_written_bounds(problem, s, sdot):
    """Extreme sddot at (s, sdot) with point contacts, by scipy's LP over [tau, f_1, f_2, sddot]:
    forces at the tips (no moments), tau_i = a_i u + b_i sdot^2 + g_i + J_tip,i^T [0; f_i] and
    sum_i [r_i x f_i; f_i] = P, written without the package's LP."""
    c = problem.dynamics.evaluate(s)
    plant, model = problem.dynamics.plant, problem.dynamics.model
    context = plant.CreateDefaultContext()
    for arm, instance in enumerate(model.arms):
        plant.SetPositions(context, instance, c.q[c.slices[arm]])
    p_WO = problem.dynamics.pose_path.evaluate(s).p
    n = c.a.size
    rows, rhs = [], []
    # Arms: tau - J_v^T f_i - a u = b sdot^2 + g, J_v the tip's translational Jacobian.
    for arm, part in enumerate(c.slices):
        J_v = c.J[arm][3:]
        for j, joint in enumerate(range(part.start, part.stop)):
            row = np.zeros(n + 7)
            row[joint], row[-1] = 1.0, -c.a[joint]
            row[n + 3 * arm:n + 3 * arm + 3] = -J_v[:, j]
            rows.append(row)
            rhs.append(c.b[joint] * sdot ** 2 + c.g[joint])
    # Object: sum_i [r_i x f_i; f_i] - H u = c_v sdot^2 + c_g, r_i from the centre of mass to tip i.
    maps = []
    for tip in model.tips:
        r = tip.CalcPoseInWorld(context).translation() - p_WO
        maps.append(np.vstack([[[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]], np.eye(3)]))
    for k in range(6):
        row = np.zeros(n + 7)
        for arm, block in enumerate(maps):
            row[n + 3 * arm:n + 3 * arm + 3] = block[k]
        row[-1] = -c.H[k]
        rows.append(row)
        rhs.append(c.c_v[k] * sdot ** 2 + c.c_g[k])
    limits = problem.torque_limits
    box = [(-l, l) for l in limits] + [(None, None)] * 7
    result = []
    for sign in (+1, -1):
        cost = np.zeros(n + 7)
        cost[-1] = -sign
        solved = linprog(cost, A_eq=np.array(rows), b_eq=np.array(rhs), bounds=box, method="highs")
        assert solved.status == 0, solved.message
        result.append(solved.x[-1])
    return min(result), max(result)


@pytest.mark.parametrize("case", ["5.1", "5.3"])
def test_soft_contact_bounds_equal_the_hand_written_lp(case):
    problem = cmms_drake.CmmsProblem(cmms_drake.paper_scenario(case, contact="soft"))
    rng = np.random.default_rng(3)
    for s, sdot in zip(rng.uniform(0, 1, 8), rng.uniform(0, 3, 8)):
        bounds = problem.acceleration_bounds(s, sdot, "lpp")
        low, high = hand_written_bounds(problem, s, sdot)
        np.testing.assert_allclose([bounds.sddot_min, bounds.sddot_max], [low, high], rtol=1e-7, atol=1e-7)


def test_point_contacts_are_never_faster_than_rigid_grasps():
    rng = np.random.default_rng(11)
    for _ in range(4):
        overrides = dict(object_mass=float(rng.uniform(1.0, 4.0)),
                         path_end=(float(rng.uniform(0.55, 0.75)), float(rng.uniform(1.25, 1.45))))
        rigid = plan(cmms_drake.paper_scenario("5.1", **overrides), "lpp", num_gridpoints=40)
        soft = plan(cmms_drake.paper_scenario("5.1", contact="soft", **overrides), "lpp", num_gridpoints=40)
        assert soft.traversal_time >= rigid.traversal_time * (1 - 1e-9), overrides


def test_soft_contact_plans_keep_their_limits_and_carry_no_moments():
    result = plan(cmms_drake.paper_scenario("5.2", contact="soft"), "lpp", num_gridpoints=60)
    check = check_plan(result, 10)
    assert check.torque_ratio <= 1.01 and check.wrench_error < 1e-8
    moments = np.array([result.wrenches.value(t).reshape(2, 6)[:, :3] for t in check.times[::25]])
    assert np.abs(moments).max() < 1e-9


@pytest.mark.parametrize("method, options", [("old", {}), ("fixed", {"alpha": 0.5})])
def test_splits_are_refused_with_point_contacts(method, options):
    with pytest.raises(cmms_drake.CmmsError, match="point contacts cannot carry"):
        plan(cmms_drake.paper_scenario("5.1", contact="soft"), method, num_gridpoints=20, **options)
