"""SymbolicCoefficients against PathDynamics and the numeric plant; its cache and its threads."""

import re
import threading
import time

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.symbolic import Variable, abs as sym_abs, atan2, cos, exp, sin, sqrt

from cmms_drake import (Arm, CarriedObject, CmmsError, CmmsProblem, CooperativeSystem, LinearPosePath,
                        MissingExtraError, build_plant, paper_scenario, plan, three_planar_arms, ur5_pair)
from cmms_drake import symbolic_dynamics
from cmms_drake.continuation import ContinuationJointPath
from cmms_drake.symbolic_dynamics import SymbolicCoefficients, clear_cache
from paths import TurningArc
from threads import assert_threads_agree

#: A spatial arm: revolute joints about z, y and y, a prismatic joint along x, revolute joints
#: about x and a skew axis; rotated joint frames, off-diagonal inertias, a rotor inertia.
SPATIAL_ARM = """<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="spatial_arm">
    <link name="base"/>
    {links}
    <frame name="tool" attached_to="l6"><pose relative_to="l6">0.02 0.05 0.12 0.3 -0.2 0.1</pose></frame>
    {joints}
  </model>
</sdf>
"""
JOINTS = [("revolute", "0 0 1", "0 0 0.1 0 0 0"), ("revolute", "0 1 0", "0 0.05 0.3 0.2 0 0"),
          ("revolute", "0 1 0", "0.4 0 0 0 0 0.3"), ("prismatic", "1 0 0", "0.3 0 0.02 0 0.1 0"),
          ("revolute", "1 0 0", "0.2 0 0 0 0 0"), ("revolute", "0.3 -0.5 0.8", "0.1 0.02 0 0.4 0.2 -0.1")]


def spatial_arm_file(directory, mass_scale=1.0):
    links, joints = [], []
    for k, (kind, axis, pose) in enumerate(JOINTS, start=1):
        mass = mass_scale * (2.0 - 0.25 * k)
        links.append(f"""<link name="l{k}"><pose relative_to="j{k}"/><inertial>
          <pose>0.05 0.01 {0.02 * k} 0.1 0.2 0.3</pose><mass>{mass}</mass><inertia>
          <ixx>{0.02 * mass}</ixx><iyy>{0.03 * mass}</iyy><izz>{0.025 * mass}</izz>
          <ixy>{0.002 * mass}</ixy><ixz>{-0.001 * mass}</ixz><iyz>{0.003 * mass}</iyz>
          </inertia></inertial></link>""")
        parent = "base" if k == 1 else f"l{k - 1}"
        rotor = ("<drake:rotor_inertia>0.02</drake:rotor_inertia><drake:gear_ratio>5</drake:gear_ratio>"
                 if k == 2 else "")
        joints.append(f"""<joint name="j{k}" type="{kind}"><pose relative_to="{parent}">{pose}</pose>
          <parent>{parent}</parent><child>l{k}</child>{rotor}<axis><xyz>{axis}</xyz>
          <limit><lower>-10</lower><upper>10</upper><effort>100</effort></limit></axis></joint>""")
    path = directory / f"spatial_arm_{mass_scale}.sdf"
    path.write_text(SPATIAL_ARM.format(links="\n".join(links), joints="\n".join(joints)))
    return str(path)


def spatial_system(directory, contact="rigid", mass_scale=1.0):
    """Two spatial arms on tilted bases holding a box, under a slanted gravity (no path is needed)."""
    model = spatial_arm_file(directory, mass_scale)
    bases = (RigidTransform(RollPitchYaw(0.3, 0.0, 0.0), [-0.6, 0.0, 0.0]),
             RigidTransform(RollPitchYaw(0.2, -0.4, 2.5), [0.6, 0.1, 0.2]))
    grasps = (RigidTransform(RollPitchYaw(0.1, 0.5, -0.3), [0.1, -0.02, 0.2]),
              RigidTransform(RollPitchYaw(-1.0, 0.2, 2.0), [0.0, 0.05, 0.25]))
    arms = [Arm(model=model, grasp=grasp, base_pose=base, base_frame="base", end_effector_frame="tool",
                name=f"arm {k}") for k, (base, grasp) in enumerate(zip(bases, grasps))]
    inertia = np.array([[0.05, 0.004, -0.002], [0.004, 0.03, 0.001], [-0.002, 0.001, 0.06]])
    return CooperativeSystem(arms, CarriedObject(3.0, inertia), LinearPosePath((0, 0, 0.5), (0.1, 0, 0.6)),
                             contact=contact, gravity=(0.3, -0.2, -9.7))


def plant_terms(model, points, q, X_WO, v1, v2):
    """The reference, from the numeric plant at one state: as PathDynamics computes it."""
    plant = model.plant
    context = plant.CreateDefaultContext()
    arm_q = np.concatenate([model.arm_position_indices(k) for k in range(len(model.arms))])
    arm_v = np.concatenate([model.arm_velocity_indices(k) for k in range(len(model.arms))])
    bar = np.arange(6) + model.bar.floating_velocities_start_in_v()
    positions = plant.GetPositions(context)
    positions[arm_q] = q
    plant.SetPositions(context, positions)
    plant.SetFloatingBaseBodyPoseInWorldFrame(context, model.bar, X_WO)
    plant.SetVelocities(context, v1)
    M = plant.CalcMassMatrix(context)
    a, b, g = M @ v1, M @ v2 + plant.CalcBiasTerm(context), -plant.CalcGravityGeneralizedForces(context)
    world = plant.world_frame()
    J = [plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, tip, point, world, world)
         [:, arm_v[s]] for tip, point, s in zip(model.tips, points, model.joint_slices())]
    P = [plant.CalcPointsPositions(context, tip, point, world).ravel()
         for tip, point in zip(model.tips, points)]
    return dict(a=a[arm_v], b=b[arm_v], g=g[arm_v], H=a[bar], c_v=b[bar], c_g=g[bar], J=J, points=np.array(P))


def close(actual, expected, what):
    expected = np.asarray(expected)
    np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(expected).max()),
                               err_msg=what)


def random_states(model, rng, m):
    """m random (q, R, p, V1, V2): joints in [-2, 2], any orientation of the object."""
    nv, n = model.plant.num_velocities(), sum(s.stop - s.start for s in model.joint_slices())
    R = np.array([RotationMatrix(RollPitchYaw(*rng.uniform(-np.pi, np.pi, 3))).matrix() for _ in range(m)])
    return (rng.uniform(-2, 2, (m, n)), R, rng.normal(size=(m, 3)), rng.normal(size=(m, nv)),
            rng.normal(size=(m, nv)))


def check_against_plant(system, m=8, seed=0):
    model = build_plant(system)
    symbolic = SymbolicCoefficients(system, model)
    q, R, p, V1, V2 = random_states(model, np.random.default_rng(seed), m)
    result = symbolic.evaluate(q, R, p, V1, V2)
    for k in range(m):
        expected = plant_terms(model, symbolic._p_EP, q[k], RigidTransform(RotationMatrix(R[k]), p[k]),
                               V1[k], V2[k])
        for name in ("a", "b", "g", "H", "c_v", "c_g", "points"):
            close(getattr(result, name)[k], expected[name], f"{name} at state {k}")
        for i, J in enumerate(expected["J"]):
            close(result.J[i][k], J, f"J of arm {i + 1} at state {k}")
        if system.contact == "soft":
            r = expected["points"] - p[k]
            for i in range(system.num_arms):
                close(result.B[k, i, :3, 3:], np.cross(r[i], -np.eye(3)), f"B of arm {i + 1}")
    return symbolic


@pytest.mark.parametrize("contact", ["rigid", "soft"])
def test_spatial_arms_equal_the_plant_at_random_states(tmp_path, contact):
    symbolic = check_against_plant(spatial_system(tmp_path, contact))
    assert symbolic.functions[0] is symbolic.functions[1]  # one structure, two base poses


@pytest.mark.parametrize("make", [lambda: paper_scenario("5.1"), three_planar_arms])
def test_planar_arms_equal_the_plant_at_random_states(make):
    check_against_plant(make())


def ur5_system():
    try:
        return ur5_pair(velocity_limits=None)
    except MissingExtraError as error:
        pytest.skip(str(error))


def test_ur5_pair_equals_the_plant_at_random_states():
    check_against_plant(ur5_system(), m=4)


@pytest.mark.parametrize("make", [lambda: paper_scenario("5.1"), lambda: paper_scenario("5.1", contact="soft"),
                                  three_planar_arms, ur5_system],
                         ids=["5.1", "5.1 soft", "three arms", "UR5"])
def test_equal_to_path_dynamics_along_the_path(make):
    dynamics = CmmsProblem(make()).dynamics
    s = np.linspace(0.0, 1.0, 21)
    expected = dynamics.evaluate_many(s)
    points, joints = dynamics.pose_path.evaluate_many(s), dynamics.joint_path.evaluate_many(s)
    V1, V2 = dynamics._path_velocities(points, joints.dq, joints.ddq)
    result = SymbolicCoefficients.of(dynamics).evaluate(joints.q, points.R, points.p, V1, V2)
    for name in ("a", "b", "g", "H", "c_v", "c_g", "B"):
        close(getattr(result, name), np.array([getattr(c, name) for c in expected]), name)
    for i in range(dynamics.system.num_arms):
        close(result.J[i], np.array([c.J[i] for c in expected]), f"J of arm {i + 1}")


@pytest.mark.parametrize("make, path", [(lambda: paper_scenario("5.2"), None), (lambda: paper_scenario("5.2"), TurningArc(0.2)),
                                        (three_planar_arms, None), (ur5_system, None)],
                         ids=["5.2", "5.2 turning", "three arms", "UR5"])
def test_path_wrenches_equal_the_plants(make, path):
    # Lambda P of the compiled pass (Newton-Euler's terms) against the plant's mass matrix and
    # bias at the same motions, point by point, on planar, turning and spatial paths.
    compiled, numeric = CmmsProblem(make(), path).dynamics, CmmsProblem(make(), path).dynamics
    numeric._symbolic = None
    rng = np.random.default_rng(4)
    s, sdot, sddot = rng.uniform(0.0, 1.0, 40), rng.uniform(0.0, 3.0, 40), rng.uniform(-20.0, 20.0, 40)
    expected = numeric.path_wrenches(s, sdot, sddot)
    close(compiled.path_wrenches(s, sdot, sddot), expected, "Lambda P")
    if path is not None:  # the bar turns: moments about the plane's normal
        assert np.abs(expected[:, 3:]).max() > 0.01
    for bad in (dict(sdot=sdot[:3]), dict(sddot=np.full(40, np.nan))):
        with pytest.raises(CmmsError, match=f"{next(iter(bad))} must be finite"):
            compiled.path_wrenches(s, **{"sdot": sdot, "sddot": sddot, **bad})


def test_functions_are_cached_by_the_arm_structure(tmp_path):
    first = SymbolicCoefficients(paper_scenario("5.1"))
    assert first.functions[0] is first.functions[1]
    assert SymbolicCoefficients(three_planar_arms()).functions == [first.functions[0]] * 3
    heavier = SymbolicCoefficients(spatial_system(tmp_path, mass_scale=2.0)).functions[0]
    assert heavier is not SymbolicCoefficients(spatial_system(tmp_path)).functions[0]
    clear_cache()
    assert SymbolicCoefficients(paper_scenario("5.1")).functions[0] is not first.functions[0]


def test_two_threads_generating_at_once_get_one_function(monkeypatch):
    clear_cache()
    generate, calls = symbolic_dynamics._generate, []

    def slow_generate(*args):
        calls.append(args)
        time.sleep(0.2)
        return generate(*args)

    monkeypatch.setattr(symbolic_dynamics, "_generate", slow_generate)
    system, barrier, results = paper_scenario("5.1"), threading.Barrier(2), [None, None]

    def build(slot):
        barrier.wait()
        results[slot] = SymbolicCoefficients(system).functions[0]

    threads = [threading.Thread(target=build, args=(slot,)) for slot in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(calls) == 1 and results[0] is results[1] is not None


def test_generated_code_equals_drake_evaluate():
    x, y = Variable("x"), Variable("y")
    e = (sin(x) * cos(y) ** 2 - 3.0 * x / (1.5 + y * y) + sqrt(1.0 + x * x) * exp(-y)
         + atan2(y, x) - sym_abs(x - 2.0 * y) + 1.0)
    source = symbolic_dynamics._source([e, sin(x) * cos(y) ** 2, 2.5], {x.get_id(): "q0", y.get_id(): "q1"},
                                       {"q": 2})
    namespace = {"np": np}
    exec(source, namespace)
    values = np.random.default_rng(3).uniform(-2, 2, (2, 50))
    out = np.empty((3, 50))
    namespace["arm_terms"](values, out)
    expected = [e.Evaluate({x: a, y: b}) for a, b in values.T]
    np.testing.assert_allclose(out[0], expected, rtol=1e-14, atol=1e-14 * np.abs(expected).max())
    assert np.all(out[2] == 2.5) and source.count("np.sin(q0)") == 1


def test_unsupported_joints_are_refused(tmp_path):
    model = tmp_path / "universal.sdf"
    model.write_text("""<?xml version="1.0"?><sdf version="1.9"><model name="u">
      <link name="base"/><link name="l1"><inertial><mass>1</mass></inertial></link>
      <frame name="tip" attached_to="l1"><pose relative_to="l1">0.1 0 0 0 0 0</pose></frame>
      <joint name="j1" type="universal"><parent>base</parent><child>l1</child>
        <axis><xyz>1 0 0</xyz></axis><axis2><xyz>0 1 0</xyz></axis2></joint></model></sdf>""")
    arm = Arm(model=str(model), grasp=RigidTransform(), base_frame="base")
    system = CooperativeSystem([arm], CarriedObject(1.0, np.eye(3) * 0.01),
                               LinearPosePath((0, 0, 0), (0, 0, 1)))
    with pytest.raises(CmmsError, match="universal"):
        SymbolicCoefficients(system)


def plant_kinematics(model, k, X_EO, q, dq):
    """Arm k's X_WO, J and Jdot q' of the point at O from the numeric plant at one state."""
    plant, tip, world = model.plant, model.tips[k], model.plant.world_frame()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, model.arms[k], q)
    plant.SetVelocities(context, model.arms[k], dq)
    p_EO = X_EO.translation()
    columns = model.arm_velocity_indices(k)
    J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, tip, p_EO, world, world)[:, columns]
    bias = plant.CalcBiasSpatialAcceleration(context, JacobianWrtVariable.kV, tip, p_EO, world, world)
    return tip.CalcPoseInWorld(context) @ X_EO, J, bias.get_coeffs()


@pytest.mark.parametrize("make", ["spatial", "UR5"])
def test_arm_kinematics_equal_the_plant_at_random_states(tmp_path, make):
    system = spatial_system(tmp_path) if make == "spatial" else ur5_system()
    model = build_plant(system)
    symbolic = SymbolicCoefficients(system, model)
    rng = np.random.default_rng(5)
    for k, arm in enumerate(system.arms):
        X_EO = RigidTransform(RollPitchYaw(*rng.uniform(-np.pi, np.pi, 3)), rng.normal(size=3) * 0.1)
        kinematics = symbolic.arm_kinematics(k, X_EO)
        n = kinematics.function.num_joints
        q, dq = rng.uniform(-2, 2, (20, n)), rng.normal(size=(20, n))
        R, p, J = kinematics.pose_and_jacobian(q)
        bias = kinematics.bias(q, dq)
        for i in range(len(q)):
            X_WO, J_expected, bias_expected = plant_kinematics(model, k, X_EO, q[i], dq[i])
            close(R[i], X_WO.rotation().matrix(), f"R_WO of arm {k + 1} at state {i}")
            close(p[i], X_WO.translation(), f"p_WO of arm {k + 1} at state {i}")
            close(J[i], J_expected, f"J of arm {k + 1} at state {i}")
            close(bias[i], bias_expected, f"Jdot q' of arm {k + 1} at state {i}")
    assert symbolic.arm_kinematics(1, X_EO).function is kinematics.function  # one structure, cached
    for k, grasp, what in ((2, X_EO, "arm index"), (True, X_EO, "arm index"), (0, np.eye(4), "X_EO")):
        with pytest.raises(CmmsError, match=what):
            symbolic.arm_kinematics(k, grasp)


def test_joint_paths_from_the_generated_kinematics_equal_the_plants():
    """The UR5 pair's continuation joint paths (which ask the generated kinematics for many s at
    once) against the same paths asking the plant alone."""
    dynamics = CmmsProblem(ur5_system()).dynamics
    s = np.random.default_rng(6).uniform(0.0, 1.0, 64)
    for k, (arm, path) in enumerate(zip(dynamics.system.arms, dynamics.joint_path.arm_paths)):
        assert path._kinematics._generated is not None
        plant_only = ContinuationJointPath(dynamics.plant, dynamics.model.arms[k], dynamics.model.tips[k],
                                           arm.grasp, dynamics.pose_path, arm.nominal_positions, arm.label(k))
        with pytest.raises(CmmsError, match="kinematics must be"):  # not a generated kinematics of 6 joints
            ContinuationJointPath(dynamics.plant, dynamics.model.arms[k], dynamics.model.tips[k], arm.grasp,
                                  dynamics.pose_path, arm.nominal_positions, arm.label(k), kinematics="fast")
        for name, generated, expected in zip(("q", "q'", "q''"), path.evaluate_many(s), plant_only.evaluate_many(s)):
            np.testing.assert_allclose(generated, expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max(),
                                       err_msg=f"{name} of arm {k + 1}")
    # threads asking one path at once get exactly the serial answers (the functions keep no state)
    path = dynamics.joint_path.arm_paths[0]
    assert_threads_agree(lambda: path.evaluate_many(s), path.evaluate_many(s))


def _numba_fails(source, name):
    raise RuntimeError("numba cannot compile this")


def test_compiled_functions_equal_the_numpy_code(monkeypatch):
    """A generated function compiles itself on its second call; where numba fails, its numpy code
    answers (and the function keeps the error). The compiled functions (one loop over the points)
    give the numpy code's terms and kinematics, for arguments that broadcast (two arms of one
    structure); threads compiling at once get one compiled function. (Fresh functions: the ones
    cached stay as the other tests find them.)"""
    clear_cache()
    try:
        system = paper_scenario("5.1")
        model = build_plant(system)
        symbolic = SymbolicCoefficients(system, model)
        states = random_states(model, np.random.default_rng(7), 30)
        X_EO = RigidTransform(RollPitchYaw(0.2, -0.1, 0.4), [0.05, 0.0, 0.1])
        kinematics = symbolic.arm_kinematics(0, X_EO)
        functions = [symbolic.functions[0]._function, kinematics.function._pose, kinematics.function._bias]
        assert not any(function.compiled for function in functions)
        n = kinematics.function.num_joints
        q, dq = np.random.default_rng(8).uniform(-2, 2, (30, n)), np.random.default_rng(9).normal(size=(30, n))
        with monkeypatch.context() as patch:
            patch.setattr(symbolic_dynamics.generated_cache, "compiled", _numba_fails)
            for _ in range(symbolic_dynamics.COMPILED_FROM_CALL):  # (the last call tries to compile)
                expected = symbolic.evaluate(*states)
                expected_kinematics = (*kinematics.pose_and_jacobian(q), kinematics.bias(q, dq))
        assert not any(function.compiled for function in functions)
        assert all(isinstance(function.compile_error, RuntimeError) for function in functions)
        threads = [threading.Thread(target=symbolic.compile) for _ in range(2)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert symbolic.functions[0].compiled and kinematics.function.compiled
        result = symbolic.evaluate(*states)
        for name in ("a", "b", "g", "H", "c_v", "c_g", "points"):
            close(getattr(result, name), getattr(expected, name), name)
        for i in range(symbolic.system.num_arms):
            close(result.J[i], expected.J[i], f"J of arm {i + 1}")
        for name, value, reference in zip(("R", "p", "J", "bias"), (*kinematics.pose_and_jacobian(q),
                                                                    kinematics.bias(q, dq)), expected_kinematics):
            close(value, reference, name)
        clear_cache()
        fresh = SymbolicCoefficients(system, model)
        close(fresh.evaluate(*states).a, expected.a, "a of a first call")
        assert not fresh.functions[0].compiled  # (the numpy code answers a first call)
        close(fresh.evaluate(*states).a, expected.a, "a of a second call")
        assert fresh.functions[0].compiled and fresh.functions[0]._function.compile_error is None
    finally:
        clear_cache()


def test_a_compiled_problem_plans_as_before(monkeypatch):
    """The UR5 pair's plans with its generated terms and the continuation's generated kinematics
    compiled (CmmsProblem.compile_dynamics, or on their first call) equal those of the numpy code
    to rounding."""
    clear_cache()
    try:
        grid = np.linspace(0.0, 1.0, 30)
        with monkeypatch.context() as patch:
            patch.setattr(symbolic_dynamics.generated_cache, "compiled", _numba_fails)
            problem = CmmsProblem(ur5_system())
            before = plan(problem.system, "lpp", gridpoints=grid, problem=problem)
        assert not any(function.compiled for function in problem.dynamics._symbolic.functions)
        problem.compile_dynamics()
        assert all(function.compiled for function in problem.dynamics._symbolic.functions)
        assert all(path._kinematics._generated.function.compiled for path in problem.dynamics.joint_path.arm_paths)
        after = plan(problem.system, "lpp", gridpoints=grid, problem=problem)
        assert after.traversal_time == pytest.approx(before.traversal_time, rel=1e-12)
        np.testing.assert_allclose(after.sdot, before.sdot, rtol=1e-10, atol=1e-12)
        CmmsProblem(paper_scenario("5.1")).compile_dynamics()  # planar arms: their terms alone
    finally:
        clear_cache()


def test_temporaries_are_released_after_their_last_use():
    """The numpy code deletes each temporary after the line that reads it last (so that its memory
    is reused at once), and computes what the source computes, bit for bit (the UR5's terms)."""
    source = ("def f(q, out):\n    q0 = q[0]\n    t2 = q0 * 2.0\n    t3 = t2 + q0\n    out[0] = t3\n"
              "    t5 = np.sin(t2)\n    out[1] = t5 * t2\n")
    assert symbolic_dynamics._released(source) == (
        "def f(q, out):\n    q0 = q[0]\n    t2 = q0 * 2.0\n    t3 = t2 + q0\n    out[0] = t3\n    del t3\n"
        "    t5 = np.sin(t2)\n    out[1] = t5 * t2\n    del t2, t5\n")
    function = CmmsProblem(ur5_system()).dynamics._symbolic.functions[0]._function
    lines = symbolic_dynamics._released(function.source).splitlines()
    for k, line in enumerate(lines):
        if line.startswith("    del "):
            for name in line[8:].split(", "):
                assert not any(re.search(rf"\b{name}\b", later) for later in lines[k + 1:]), name
    assert sum(line.startswith("    del ") for line in lines) > 100
    arguments = [np.random.default_rng(3).uniform(-1.0, 1.0, (size, 2, 50)) for size in function.sizes.values()]
    plain = np.empty((function.rows, 2, 50))
    symbolic_dynamics._compiled(function.source, function.name)(*arguments, plain)
    np.testing.assert_array_equal(function(arguments), plain)


def test_a_generated_function_compiles_to_the_same_values():
    """A small generated source as numpy code and as numba's loop over the points: the same values
    (NaN where both make it), over broadcast arguments of any trailing shape."""
    source = ("def f(q, p, out):\n    q0 = q[0]\n    q1 = q[1]\n    p0 = p[0]\n    t4 = np.sqrt(q0)\n"
              "    t5 = q1 * p0 - 2.5\n    out[0] = t4\n    out[1] = t5\n    out[2] = 0.0\n")
    function = symbolic_dynamics.GeneratedFunction(source, "f", {"q": 2, "p": 1}, 3)
    q, p = np.random.default_rng(10).uniform(-2.0, 2.0, (2, 3, 5)), np.full((1, 3, 1), 0.5)
    expected = np.empty((3, 3, 5))
    with np.errstate(invalid="ignore"):  # (sqrt of the negative ones)
        symbolic_dynamics._compiled(source, "f")(q, p, expected)
    assert np.isnan(expected[0]).any()
    assert not function.compiled
    with np.errstate(invalid="ignore"):
        np.testing.assert_array_equal(function((q, p)), expected)  # (the numpy code answers a first call)
    assert not function.compiled
    np.testing.assert_allclose(function((q, p)), expected, rtol=1e-15, atol=0.0)
    assert function.compiled  # (on its second call)
    np.testing.assert_array_equal(function((q[:, 0, 0], p[:, 0, 0])), expected[:, 0, 0])
    for bad, what in (((q,), "takes arrays of"), ((q[:1], p), "takes arrays of"),
                      ((q[:, :, :2], p[:, :2, :]), "do not broadcast"), ((q[:, :2], p), "do not broadcast")):
        with pytest.raises(CmmsError, match=what):
            function(bad)


def test_a_loop_that_differs_from_the_numpy_code_is_refused(monkeypatch):
    """compile() refuses a loop whose values differ from the numpy code's with the package's error;
    compiled on a call, the function then answers with its numpy code."""
    source = "def f(q, out):\n    q0 = q[0]\n    t2 = q0 * 3.0\n    out[0] = t2\n"

    def wrong(loop_source, name):
        def loop(q, out):
            out[0] = q[0] * 3.0 + 1e-9
        return loop

    monkeypatch.setattr(symbolic_dynamics.generated_cache, "compiled", wrong)
    with pytest.raises(CmmsError, match="differs from its numpy code"):
        symbolic_dynamics.GeneratedFunction(source, "f", {"q": 1}, 1).compile()
    function = symbolic_dynamics.GeneratedFunction(source, "f", {"q": 1}, 1)
    for _ in range(symbolic_dynamics.COMPILED_FROM_CALL):
        np.testing.assert_array_equal(function((np.array([[1.0, 2.0]]),)), [[3.0, 6.0]])
    assert not function.compiled and isinstance(function.compile_error, CmmsError)
