"""Eq. (5)-(6) coefficients against Drake's inverse dynamics along random smooth motions."""

import contextlib

import numpy as np
import pytest
from pydrake.multibody.tree import MultibodyForces

from cmms_drake import CmmsError, CmmsProblem, build_plant, paper_scenario, three_planar_arms
from cmms_drake.dynamics import split_torque_ratios
from paths import TurningArc


def random_motion(rng):
    """A random smooth s(t) inside [0, 1]: returns (s, sdot, sddot) at a random t."""
    a, w, phase, t = rng.uniform(0.05, 0.45), rng.uniform(1, 8), rng.uniform(0, 2 * np.pi), rng.uniform(0, 3)
    s = 0.5 + a * np.sin(w * t + phase)
    return s, a * w * np.cos(w * t + phase), -a * w * w * np.sin(w * t + phase)


def inverse_dynamics(plant, context, vdot):
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(context, forces)
    return plant.CalcInverseDynamics(context, vdot, forces)


@pytest.mark.parametrize("case", ["5.1", "5.3"])
def test_coefficients_equal_inverse_dynamics(case):
    problem = CmmsProblem(paper_scenario(case, path_end=(0.6, 1.5)))
    dynamics = problem.dynamics
    plant, context = dynamics.plant, dynamics.context
    rng = np.random.default_rng(1)
    arm_v = np.concatenate([dynamics.model.arm_velocity_indices(i) for i in range(2)])
    bar_v = np.arange(6, 12)
    for _ in range(20):
        s, sdot, sddot = random_motion(rng)
        c = dynamics.evaluate(s)
        vdot = dynamics.set_motion(context, c, sdot, sddot)
        expected = inverse_dynamics(plant, context, vdot)
        arms = c.a * sddot + c.b * sdot ** 2 + c.g
        obj = c.required_wrench(sdot, sddot)
        np.testing.assert_allclose(arms.ravel(), expected[arm_v], rtol=1e-9, atol=1e-9 * np.abs(expected).max())
        np.testing.assert_allclose(obj, expected[bar_v], rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("carrier", [0, 1])
def test_jacobian_transpose_carries_the_object(carrier):
    """With the bar welded to one arm, that arm's inverse dynamics is tau_i with F_i = P (eq. 5)."""
    scenario = paper_scenario("5.1")
    dynamics = CmmsProblem(scenario).dynamics
    welded = build_plant(scenario, weld_object_to=carrier)
    plant = welded.plant
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(2)
    for _ in range(10):
        s, sdot, sddot = random_motion(rng)
        c = dynamics.evaluate(s)
        wrenches = np.zeros((2, 6))
        wrenches[carrier] = c.required_wrench(sdot, sddot)
        torques = c.arm_torques(sdot, sddot, wrenches)
        q, v, vdot = np.zeros(6), np.zeros(6), np.zeros(6)
        for arm in range(2):
            index = welded.arm_velocity_indices(arm)
            q[index], v[index] = c.q[c.slices[arm]], c.dq[c.slices[arm]] * sdot
            vdot[index] = c.dq[c.slices[arm]] * sddot + c.ddq[c.slices[arm]] * sdot ** 2
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        expected = inverse_dynamics(plant, context, vdot)
        for arm in range(2):
            np.testing.assert_allclose(torques[c.slices[arm]], expected[welded.arm_velocity_indices(arm)],
                                       rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_jacobians_move_the_object_with_the_path(problem_51):
    """Kinematic closure: J_i q_i' equals the object's spatial velocity per unit sdot."""
    dynamics = problem_51.dynamics
    for s in np.linspace(0, 1, 5):
        c = dynamics.evaluate(s)
        point = dynamics.path.evaluate(s)
        expected = np.array([0, 0, 0, point.dp[0], 0, point.dp[1]])
        for arm in range(2):
            np.testing.assert_allclose(c.J[arm] @ c.dq[c.slices[arm]], expected, atol=1e-12)


def test_soft_contact_maps_grasp_forces_to_the_centre_of_mass():
    dynamics = CmmsProblem(paper_scenario("5.1", contact="soft")).dynamics
    c = dynamics.evaluate(0.4)
    f = np.array([1.0, 2.0, 3.0])
    wrench = np.concatenate([np.zeros(3), f])
    for arm, sign in enumerate((-1.0, 1.0)):
        r = np.array([sign * 0.1, 0.0, 0.0])
        np.testing.assert_allclose(c.B[arm] @ wrench, np.concatenate([np.cross(r, f), f]), atol=1e-12)
        # J_i is the tip's Jacobian: its point moves with the grasp point.
        point = dynamics.path.evaluate(0.4)
        np.testing.assert_allclose(c.J[arm][3:] @ c.dq[c.slices[arm]], [point.dp[0], 0, point.dp[1]], atol=1e-12)


def test_curved_turning_path_equals_inverse_dynamics():
    """The path interface carries curvature and rotation into q'', H and c (eq. 6)."""
    problem = CmmsProblem(paper_scenario("5.1"), path=TurningArc())
    dynamics = problem.dynamics
    plant, context = dynamics.plant, dynamics.context
    arm_v = np.concatenate([dynamics.model.arm_velocity_indices(i) for i in range(2)])
    bar_v = np.arange(6, 12)
    rng = np.random.default_rng(5)
    for _ in range(10):
        s, sdot, sddot = random_motion(rng)
        c = dynamics.evaluate(s)
        dynamics.set_motion(context, c, sdot, sddot)
        point = dynamics.path.evaluate(s)
        normal = np.array([0.0, -1.0, 0.0])
        v1, v2 = np.zeros(12), np.zeros(12)
        v1[arm_v], v2[arm_v] = c.dq.ravel(), c.ddq.ravel()
        v1[bar_v] = np.concatenate([point.dtheta * normal, [point.dp[0], 0, point.dp[1]]])
        v2[bar_v] = np.concatenate([point.ddtheta * normal, [point.ddp[0], 0, point.ddp[1]]])
        plant.SetVelocities(context, v1 * sdot)
        expected = inverse_dynamics(plant, context, v1 * sddot + v2 * sdot ** 2)
        scale = np.abs(expected).max()
        np.testing.assert_allclose((c.a * sddot + c.b * sdot ** 2 + c.g).ravel(), expected[arm_v], atol=1e-9 * scale)
        np.testing.assert_allclose(c.required_wrench(sdot, sddot), expected[bar_v], atol=1e-9 * scale)
        # The tips turn with the bar: J_i q_i' is the bar's spatial velocity per unit sdot at its centre.
        for arm in range(2):
            np.testing.assert_allclose(c.J[arm] @ c.dq[c.slices[arm]], v1[bar_v], atol=1e-12)


def test_points_evaluated_ahead_answer_later_evaluations_of_any_of_them(problem_51, monkeypatch):
    dynamics = problem_51.dynamics
    grid = np.linspace(0.0, 1.0, 11)
    middles = grid[:-1] + 0.5 * np.diff(grid)
    expected = dynamics.evaluate_many(middles[::-1])  # outside remembered(): evaluated each time
    with dynamics.remembered():
        dynamics.evaluate_ahead(np.concatenate([grid, middles]))
        calls = []
        evaluate = dynamics._evaluate_many
        monkeypatch.setattr(dynamics, "_evaluate_many", lambda s: calls.append(s) or evaluate(s))
        found = dynamics.evaluate_many(middles[::-1])
        assert dynamics.evaluate_many(grid).s.tolist() == grid.tolist()
        assert not calls  # both from the one evaluation ahead
        for name in ("q", "dq", "a", "b", "g", "H", "c_v", "path_frame"):
            np.testing.assert_array_equal(getattr(found, name), getattr(expected, name))
        dynamics.evaluate_many(middles + 1e-3)  # not among them: evaluated
        assert len(calls) == 1
    monkeypatch.undo()
    with dynamics.remembered():  # forgotten after the block
        calls = []
        monkeypatch.setattr(dynamics, "_evaluate_many", lambda s: calls.append(s) or evaluate(s))
        dynamics.evaluate_many(grid)
        assert len(calls) == 1


def test_joint_motion_is_the_coefficients_joint_path(problem_51):
    s = np.linspace(0.0, 1.0, 7)
    expected = problem_51.dynamics.evaluate_many(s)
    for remembered in (False, True):
        with problem_51.dynamics.remembered() if remembered else contextlib.nullcontext():
            q, dq, ddq = problem_51.dynamics.joint_motion(s)
        np.testing.assert_array_equal(q, expected.q)
        np.testing.assert_array_equal(dq, expected.dq)
        np.testing.assert_array_equal(ddq, expected.ddq)
    with pytest.raises(CmmsError, match=r"must lie in \[0, 1\]"):
        problem_51.dynamics.joint_motion([0.5, 1.5])


def test_motions_and_states_set_the_plant_as_set_motion_does():
    """PathDynamics.motions at many points at once, and set_state from them, give set_motion's
    state and vdot at each; bad input is the package's error."""
    dynamics = CmmsProblem(paper_scenario("5.1")).dynamics
    rng = np.random.default_rng(4)
    s, sdot, sddot = rng.uniform(0.0, 1.0, 6), rng.uniform(0.0, 5.0, 6), rng.uniform(-50.0, 50.0, 6)
    series = dynamics.evaluate_many(s)
    R, p, v, vdot = dynamics.motions(s, series.dq, series.ddq, sdot, sddot)
    plant = dynamics.plant
    one, many = plant.CreateDefaultContext(), plant.CreateDefaultContext()
    for k, c in enumerate(series):
        expected = dynamics.set_motion(one, c, sdot[k], sddot[k])
        dynamics.set_state(many, c.q, R[k], p[k], v[k])
        np.testing.assert_array_equal(vdot[k], expected)
        np.testing.assert_array_equal(plant.GetPositionsAndVelocities(many), plant.GetPositionsAndVelocities(one))
    good = dict(s=s, dq=series.dq, ddq=series.ddq, sdot=sdot, sddot=sddot)
    for bad in (dict(s=np.append(s[:5], 1.5)), dict(dq=series.dq[:, :2]), dict(sdot=np.full(6, np.nan)),
                dict(sddot=[True] * 6)):
        with pytest.raises(CmmsError, match=f"{next(iter(bad))}|path parameters"):
            dynamics.motions(**{**good, **bad})
    c = series[0]
    good = dict(q=c.q, R=R[0], p=p[0], v=v[0])
    for bad in (dict(q=c.q[:2]), dict(R=2.0 * R[0]), dict(p="x"), dict(v=np.full(v.shape[1], np.inf))):
        with pytest.raises(CmmsError, match=next(iter(bad))):
            dynamics.set_state(many, **{**good, **bad})


@pytest.mark.parametrize("system", ["5.1", "three arms"])
def test_split_torque_ratios_are_those_of_the_split_torques(system):
    """The compiled pass over the samples gives max_j |tau_j| / limit_j of arm_torques with the
    wrenches alpha_i P + eps_i (eq. 29) and its joint (the first of equal ones, as np.argmax):
    samples at repeated points, two and three arms, an unbounded joint (ratio 0); indices and
    shapes that do not fit get the package's error (the compiled pass checks no bounds)."""
    scenario = paper_scenario("5.1") if system == "5.1" else three_planar_arms()
    problem = CmmsProblem(scenario)
    rng = np.random.default_rng(4)
    c = problem.dynamics.evaluate_many(np.linspace(0.0, 1.0, 7))
    index = rng.integers(0, 7, 40)
    K, n = problem.system.num_arms, problem.dynamics.num_joints
    sdot, u = rng.uniform(0.0, 3.0, 40), rng.uniform(-5.0, 5.0, 40)
    shares, internal = rng.dirichlet(np.ones(K), 40), rng.normal(size=(K, 6))
    limits = rng.uniform(20.0, 80.0, n)
    limits[1] = np.inf
    taken = c.take(index)
    tau = taken.arm_torques(sdot, u, shares[:, :, None] * taken.required_wrench(sdot, u)[:, None, :] + internal)
    expected = np.abs(tau) / limits
    ratios, joints = split_torque_ratios(c, index, sdot, u, shares, internal, limits)
    np.testing.assert_allclose(ratios, expected.max(axis=1), rtol=1e-14, atol=0.0)
    np.testing.assert_array_equal(joints, expected.argmax(axis=1))
    assert not np.any(joints == 1)
    ties = split_torque_ratios(c, index[:3], np.zeros(3), np.zeros(3), shares[:3], np.zeros((K, 6)), np.full(n, np.inf))
    np.testing.assert_array_equal(ties[0], 0.0)
    np.testing.assert_array_equal(ties[1], 0)
    good = dict(index=index, sdot=sdot, sddot=u, shares=shares, internal=internal, limits=limits)
    for name, bad, message in (("index", np.array([0, 7]), r"index must be whole numbers in \[0, 7\)"),
                               ("index", np.array([0.0, 1.0]), "index must be whole numbers"),
                               ("sdot", sdot[:-1], r"sdot must have shape \(40,\)"),
                               ("shares", shares[:, :1], "shares must have shape"),
                               ("internal", np.zeros((K, 3)), "internal must have shape"),
                               ("limits", "strong", "limits must be numbers")):
        with pytest.raises(CmmsError, match=message):
            split_torque_ratios(c, **{**good, name: bad})
