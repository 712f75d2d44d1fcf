"""Eq. (5)-(6) coefficients at many path points at once, generated from Drake's symbolic plant.

:class:`~cmms_drake.dynamics.PathDynamics` asks the numeric plant point by point (tens of
microseconds of pybind calls each). :class:`SymbolicCoefficients` computes the same quantities for
m points with one generated function per arm model:

* Each arm is parsed alone (:func:`cmms_drake.robots.load_arm`) with its base frame B
  as the world, converted with ``ToSymbolic()``, and asked for its inverse dynamics
  (``CalcInverseDynamics``: M v' and M v'' + C(q, v') v'), gravity forces (linear in
  the gravity vector g_B), the Jacobian of a point P of its end-effector frame and P's
  position, with q, v', v'', p_EP and g_B symbolic. The expressions are walked once
  (``Expression.Unapply``), common subexpressions computed once, and written out as
  straight-line numpy code over arrays of the points (all arms of one model in one call).
  Its second call compiles it with numba as one loop over the points (checked against the
  numpy code; about 0.5 s for the paper's arm, 2.5 s for a UR5's terms, the first time on a
  machine, then loaded from :mod:`~cmms_drake.generated_cache`), which answers from then on:
  the numpy code's small operations cost more than their arithmetic (the terms of two arms at
  a plan's 199 points: 66 us instead of 144 for the paper's arms, 0.11 ms instead of 1.1 for
  the UR5 pair's); where numba fails, the numpy code answers.
  Functions are cached by the arm's structure (bodies, inertias, joints, rotor
  inertias, end-effector frame), so identical arms share one, whatever their base pose.
* The base pose X_WB turns the results into the world (J, P) numerically.
* The object is a free body with its frame O at its centre of mass; with generalized
  velocity V = [w_WO; v_WO] (world), its terms are Newton-Euler's in closed form:
  H = [I_W w'; m v'], c_v = [I_W w'' + w' x I_W w'; m v''], c_g = [0; -m g], where
  I_W = R_WO I_O R_WO^T.

Supported: revolute, prismatic and weld joints, no force elements but gravity (else
CmmsError). The tests hold every term to the full numeric plant.
"""

import re
import sys
import threading
from typing import NamedTuple

import numpy as np
from numba import njit
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces_
from pydrake.symbolic import Expression, ExpressionKind, MakeVectorVariable

from cmms_drake import generated_cache
from cmms_drake.errors import CmmsError, check_count, plain
from cmms_drake.layout import PlantLayout, arm_structure_key, plant_layout
from cmms_drake.model import CmmsModel, arm_package_paths
from cmms_drake.robots import load_arm
from cmms_drake.system import as_system


class CoefficientArrays(NamedTuple):
    """The coefficients of eq. (5)-(6) at m points, as in :class:`~cmms_drake.dynamics.DynamicsCoefficients`.

    Attributes:
        a, b, g: arm terms M q', M q'' + C(q, q') q', -tau_g of all joints, shape (m, n), N m (or N).
        J: each arm's Jacobian of its point P in the world, rows [w; v], (K,) of shape (m, 6, n_i).
        B: wrench maps of eq. (3), shape (m, K, 6, 6).
        H, c_v, c_g: object terms of eq. (6), each shape (m, 6), [moment; force] in the world.
        points: each arm's point P in the world, shape (m, K, 3), m.
    """

    a: np.ndarray
    b: np.ndarray
    g: np.ndarray
    J: tuple
    B: np.ndarray
    H: np.ndarray
    c_v: np.ndarray
    c_g: np.ndarray
    points: np.ndarray


def _compiled(source, name):
    """The function ``name`` that the generated ``source`` defines."""
    namespace = {"np": np}
    exec(compile(source, f"<cmms_drake symbolic {name}>", "exec"), namespace)
    return namespace[name]


def _looped(source):
    """The generated ``source`` (:func:`_source`) as one loop over the points (its arguments' and
    out's second axis, k), each point's values scalars, for numba: the same operations in the same
    order at every point. (Its constants stay literals: made arguments, they would let arms that
    differ in their numbers only share one compilation, but that compiles two to three times
    longer, 6 s instead of 2.5 for the UR5's terms.)"""
    header, *body = source.splitlines()
    lines = [header, "    for k in range(out.shape[1]):"]
    for line in body:
        line = re.sub(r"^(    \w+ = [a-z])\[(\d+)\]$", r"\1[\2, k]", line)  # an argument's row
        lines.append("    " + re.sub(r"^    out\[(\d+)\] =", r"    out[\1, k] =", line))
    return "\n".join(lines) + "\n"


def _released(source):
    """The generated ``source`` (:func:`_source`) with each temporary deleted after its last use:
    the numpy code's thousands of temporaries (an array over the points each) then reuse a few
    arrays' memory, which stays in the cache, instead of holding megabytes until the function
    returns (the UR5's terms: 10% faster, and no page faults when the heap shrinks after)."""
    header, *body = source.splitlines()
    last = {}  # temporary -> index of the line that reads it last
    for k, line in enumerate(body):
        for name in _TEMPORARY.findall(line.split(" = ", 1)[1]):
            last[name] = k
    released = {}
    for name, k in last.items():
        released.setdefault(k, []).append(name)
    lines = [header]
    for k, line in enumerate(body):
        lines.append(line)
        if k in released:
            lines.append(f"    del {', '.join(sorted(released[k]))}")
    return "\n".join(lines) + "\n"


#: A temporary's name in the generated code (:func:`_source`'s ``t<line>``).
_TEMPORARY = re.compile(r"\bt\d+\b")


def _terms_arguments(n):
    """The rows of the arguments of an arm's generated terms (n joints): q, v = v1, w = v2,
    p = p_EP and g = g_B."""
    return {"q": n, "v": n, "w": n, "p": 3, "g": 3}


def _pose_arguments(n):
    """The rows of the arguments of an arm's generated pose: q and p = p_EP."""
    return {"q": n, "p": 3}


def _bias_arguments(n):
    """The rows of the arguments of an arm's generated bias: q, v = q' and p = p_EP."""
    return {"q": n, "v": n, "p": 3}


#: The call of a generated function that compiles it (:meth:`GeneratedFunction.compile`): its
#: first call answers with the numpy code, as a function called once (a script's one plan) is not
#: worth compiling; the second compiles it (about 0.5 s for the paper's arm the first time on a
#: machine), and it answers from then on.
COMPILED_FROM_CALL = 2


class GeneratedFunction:
    """One generated function of rows of arrays (:func:`_source`): numba's compilation of it as one
    loop over the points (:meth:`compile`, on its :data:`COMPILED_FROM_CALL`-th call), before that
    or where compiling fails its numpy code (thread-safe).

    Args:
        source: the generated source of ``def <name>(<arguments>, out)``.
        name: its name.
        sizes: each argument's rows, in order (a dict).
        rows: the rows of out.
    """

    def __init__(self, source, name, sizes, rows):
        self.source, self.name, self.sizes, self.rows = source, name, dict(sizes), rows
        self._numpy, self._loop = _compiled(_released(source), name), None
        #: Why the loop does not answer, once compiling it on a call failed (else None).
        self.compile_error = None
        self._lock, self._calls = threading.Lock(), 0

    @property
    def compiled(self):
        """Whether numba's loop answers."""
        return self._loop is not None

    def __call__(self, arguments):
        """The ``rows`` results over the arguments' broadcast trailing shape (arrays, each with
        its ``sizes`` rows first, else the package's error)."""
        shape = self._shape(arguments)
        self._calls += 1
        if self._loop is None and self.compile_error is None and self._calls >= COMPILED_FROM_CALL:
            try:
                self.compile()
            except Exception as error:  # (numba's own errors too) the numpy code answers alike
                self.compile_error = error
        if self._loop is None:
            return self._numpy_values(arguments, shape)
        flat = [np.ascontiguousarray(np.broadcast_to(x, x.shape[:1] + shape), dtype=float).reshape(x.shape[0], -1)
                for x in arguments]
        out = np.empty((self.rows, flat[0].shape[1]))
        self._loop(*flat, out)
        return out.reshape((self.rows,) + shape)

    def _shape(self, arguments):
        """The arguments' broadcast trailing shape, or the package's error."""
        shapes = [np.shape(x) for x in arguments]
        if [shape[:1] for shape in shapes] != [(size,) for size in self.sizes.values()]:
            raise CmmsError(f"{self.name} takes arrays of {list(self.sizes.values())} rows, got shapes {shapes}")
        try:
            return np.broadcast_shapes(*(shape[1:] for shape in shapes))
        except ValueError:
            raise CmmsError(f"{self.name}: the arguments' shapes {shapes} do not broadcast") from None

    def _numpy_values(self, arguments, shape):
        out = np.empty((self.rows,) + shape)
        self._numpy(*arguments, out)
        return out

    def compile(self):
        """Compile the loop (seconds for a spatial arm's terms the first time on a machine, then
        loaded from :mod:`~cmms_drake.generated_cache`), check it against the numpy code at random
        points (the package's error if they differ beyond rounding) and answer with it from then on."""
        with self._lock:
            if self._loop is not None:
                return
            loop = generated_cache.compiled(_looped(self.source), self.name)
            rng = np.random.default_rng(0)
            probe = [rng.uniform(-2.0, 2.0, (size, 8)) for size in self.sizes.values()]
            with np.errstate(all="ignore"):  # (random values may leave an operation's domain)
                expected, out = self._numpy_values(probe, (8,)), np.empty((self.rows, 8))
                loop(*probe, out)
            scale = max(1.0, np.abs(expected[np.isfinite(expected)]).max(initial=0.0))
            if not np.allclose(out, expected, rtol=1e-12, atol=1e-12 * scale, equal_nan=True):
                raise CmmsError(f"the compiled {self.name} differs from its numpy code (a numba bug?)")
            self._loop = loop


class ArmFunction:
    """The generated terms of one arm model, in its base frame B, vectorized over rows.

    Attributes:
        num_joints: n, the arm's joints (in the order of the full plant's velocities).
        source: the generated Python source.
    """

    def __init__(self, num_joints, source):
        self.num_joints = num_joints
        self.source = source
        self._function = GeneratedFunction(source, "arm_terms", _terms_arguments(num_joints), 9 * num_joints + 3)

    @property
    def compiled(self):
        """Whether numba's loop answers (:meth:`compile`)."""
        return self._function.compiled

    def compile(self):
        """:meth:`GeneratedFunction.compile` the terms."""
        self._function.compile()

    def __call__(self, q, v1, v2, p_EP, g_B):
        """The arm's terms at many points, row k of every argument and of the result being
        one quantity's values (of any shape that broadcasts, e.g. (m,) or (arms, m)).

        Args:
            q, v1, v2: joint positions (rad or m), their first and second path derivatives, (n, ...).
            p_EP: the point P in the end-effector frame E, (3, ...), m.
            g_B: gravity in the base frame, (3, ...), m/s^2.

        Returns:
            Shape (9 n + 3, ...): rows a, b, g (n each), J_B row-major (6 n: rows [w; v] in B)
            and p_BP (3), m.
        """
        return self._function((q, v1, v2, p_EP, g_B))


class ArmKinematicsFunction:
    """The generated kinematics of one arm model in its base frame B, vectorized over rows (as
    :class:`ArmFunction`): what inverse kinematics along a path asks of the plant
    (:class:`~cmms_drake.continuation.ContinuationJointPath`), for many configurations at once.

    Attributes:
        num_joints: n, the arm's joints.
        pose_source, bias_source: the generated Python sources.
    """

    def __init__(self, num_joints, pose_source, bias_source):
        self.num_joints = num_joints
        self.pose_source, self.bias_source = pose_source, bias_source
        self._pose = GeneratedFunction(pose_source, "arm_pose", _pose_arguments(num_joints), 12 + 6 * num_joints)
        self._bias = GeneratedFunction(bias_source, "arm_bias", _bias_arguments(num_joints), 6)

    @property
    def compiled(self):
        """Whether numba's loops answer (:meth:`compile`)."""
        return self._pose.compiled and self._bias.compiled

    def compile(self):
        """:meth:`GeneratedFunction.compile` the pose and the bias."""
        self._pose.compile()
        self._bias.compile()

    def pose(self, q, p_EP):
        """Shape (12 + 6 n, ...): R_BE row-major (9), p_BP (3, m) and J_B row-major (6 n: rows
        [w; v] in B, per unit joint velocity) of the point P (``p_EP`` (3, ...) in E, m) at the
        joint positions ``q`` (n, ...)."""
        return self._pose((q, p_EP))

    def bias(self, q, v, p_EP):
        """Shape (6, ...): Jdot v = [alpha; a] of P in B (rad/s^2, m/s^2 per unit v^2) at joint
        positions ``q`` and velocities ``v`` (n, ...), P at ``p_EP`` (3, ...) in E."""
        return self._bias((q, v, p_EP))


class PlacedArmKinematics:
    """An :class:`ArmKinematicsFunction` in the world: the arm's base B at X_WB, the held
    object's frame O at X_EO in E. The same questions as the plant's, for m configurations:

    Args:
        function: the arm's :class:`ArmKinematicsFunction`.
        X_WB, X_EO: ``RigidTransform``.
    """

    def __init__(self, function, X_WB, X_EO):
        self.function = function
        self._R_WB, self._p_WB = X_WB.rotation().matrix(), X_WB.translation()
        self._R_EO, self._p_EO = X_EO.rotation().matrix(), X_EO.translation()[:, None]

    def pose_and_jacobian(self, q):
        """X_WO and J of O's point at q (m, n): R (m, 3, 3), p (m, 3) and J (m, 6, n), rows
        [w; v] in the world."""
        return self._posed(self.function.pose(np.ascontiguousarray(q.T), self._p_EO))

    def bias(self, q, dq):
        """Jdot q' = [alpha; a] of O's point for v = q' (m, 6), in the world."""
        return self._biased(self.function.bias(np.ascontiguousarray(q.T), np.ascontiguousarray(dq.T), self._p_EO))

    @staticmethod
    def together(name, placed, arguments):
        """``[arm.<name>(*a) for arm, a in zip(placed, arguments)]`` (name "pose_and_jacobian" or
        "bias") for placed arms of one function, in one call of it: their points side by side
        (each arm's values as its own call's)."""
        if name not in _TOGETHER:
            raise CmmsError(f"together answers {' or '.join(_TOGETHER)}, not {plain(name)}")
        method, answer = _TOGETHER[name]
        counts = [len(parts[0]) for parts in arguments]
        rows = [np.ascontiguousarray(np.concatenate(parts).T) for parts in zip(*arguments)]  # q (n, M), dq
        p_EO = np.concatenate([np.broadcast_to(arm._p_EO, (3, count)) for arm, count in zip(placed, counts)], axis=1)
        out = getattr(placed[0].function, method)(*rows, p_EO)
        parts = np.split(out, np.cumsum(counts)[:-1], axis=1)
        return [answer(arm, np.ascontiguousarray(part)) for arm, part in zip(placed, parts)]

    def _posed(self, out):
        """:meth:`pose_and_jacobian` from the function's pose (12 + 6 n, m)."""
        m, n = out.shape[1], (out.shape[0] - 12) // 6
        R = self._R_WB @ out[:9].T.reshape(m, 3, 3) @ self._R_EO
        J, p = _in_world(self._R_WB, self._p_WB, out[12:], out[9:12], n)
        return R, p, J

    def _biased(self, out):
        """:meth:`bias` from the function's bias (6, m)."""
        return (self._R_WB @ out.reshape(2, 3, -1)).reshape(6, -1).T


#: PlacedArmKinematics.together's questions: the function's method and the placed answer of each.
_TOGETHER = {"pose_and_jacobian": ("pose", PlacedArmKinematics._posed), "bias": ("bias", PlacedArmKinematics._biased)}


def _in_world(R_WB, p_WB, J_B, p_BP, n):
    """A point's Jacobians (m, 6, n), rows [w; v], and positions (m, 3) in the world from those in
    an arm's base B at X_WB: J_B row-major (6 n, m) and p_BP (3, m), as the generated functions
    give them."""
    m = J_B.shape[-1]
    J = (R_WB @ J_B.reshape(2, 3, n * m)).reshape(6, n, m).transpose(2, 0, 1)
    return np.ascontiguousarray(J), p_WB + p_BP.T @ R_WB.T


_CACHE = {}
_LOCK = threading.Lock()


def _arm_function(arm, key, joint_names, tip_name, generate):
    """The cached function that ``generate`` (:func:`_generate`: an :class:`ArmFunction`;
    :func:`_generate_kinematics`: an :class:`ArmKinematicsFunction`) makes of ``arm`` (a
    :class:`~cmms_drake.system.Arm`) whose structure is ``key`` (:func:`~cmms_drake.layout.arm_structure_key`),
    generated on first use. Thread-safe: one lock serializes generation, so threads asking at
    once get one function."""
    with _LOCK:
        function = _CACHE.get((generate, key))
        if function is None:
            function = _CACHE[generate, key] = generate(arm, key, joint_names, tip_name)
        return function


def clear_cache():
    """Forget every generated function."""
    with _LOCK:
        _CACHE.clear()


def _parsed(arm, key, tip_name):
    """``arm`` parsed alone with its base frame at the world (a finalized plant and its
    instance), checked to have the structure ``key``."""
    plant = MultibodyPlant(0.0)
    instance = load_arm(plant, arm.model, "arm", RigidTransform(),
                        package_paths=arm_package_paths(arm),
                        base_frame=arm.base_frame)
    plant.Finalize()
    if arm_structure_key(plant, instance, plant.GetFrameByName(tip_name, instance)) != key:
        raise CmmsError(f"{arm.model}: the model parsed again differs from the plant's (a changed file?)")
    return plant, instance


def _generate(arm, key, joint_names, tip_name):
    """Parse ``arm`` alone with its base frame at the world, check its structure is ``key``
    and generate its :class:`ArmFunction`."""
    plant, instance = _parsed(arm, key, tip_name)
    if plant.num_force_elements() != 1:
        raise CmmsError(f"{arm.model}: symbolic coefficients support no force elements but gravity")
    n = len(joint_names)
    sizes = _terms_arguments(n)
    variables = {name: MakeVectorVariable(size, name) for name, size in sizes.items()}
    joints = [plant.GetJointByName(name, instance) for name in joint_names]
    with np.errstate(all="ignore"):  # numpy checks the FPU flags after Drake's symbolic arithmetic
        outputs = _arm_expressions(plant.ToSymbolic(), joints, plant.GetFrameByName(tip_name, instance).index(),
                                   *(_expressions(x) for x in variables.values()))
    return ArmFunction(n, _source(outputs, _inputs(variables), sizes))


def _inputs(variables):
    """The generated code's name of each Variable's id: "q0" is row 0 of argument q."""
    return {var.get_id(): f"{name}{k}" for name, vector in variables.items() for k, var in enumerate(vector)}


def _generate_kinematics(arm, key, joint_names, tip_name):
    """:class:`ArmKinematicsFunction` of ``arm`` (parsed alone, as :func:`_generate` does)."""
    plant, instance = _parsed(arm, key, tip_name)
    n = len(joint_names)
    sizes = _bias_arguments(n)
    variables = {name: MakeVectorVariable(size, name) for name, size in sizes.items()}
    joints = [plant.GetJointByName(name, instance) for name in joint_names]
    symbolic = plant.ToSymbolic()
    context = symbolic.CreateDefaultContext()
    q, v, p_EP = (_expressions(x) for x in variables.values())
    symbolic.SetPositions(context, _placed(q, [joint.position_start() for joint in joints]))
    columns = [joint.velocity_start() for joint in joints]
    symbolic.SetVelocities(context, _placed(v, columns))
    frame, world = symbolic.get_frame(plant.GetFrameByName(tip_name, instance).index()), symbolic.world_frame()
    with np.errstate(all="ignore"):
        R_BE = frame.CalcPoseInWorld(context).rotation().matrix()
        J, p_BP = _point_rows(symbolic, context, frame, p_EP, columns)
        bias = symbolic.CalcBiasSpatialAcceleration(context, JacobianWrtVariable.kV, frame, p_EP, world, world)
    pose = np.concatenate([R_BE.ravel(), p_BP, J])
    return ArmKinematicsFunction(n, _source(pose, _inputs(variables), _pose_arguments(n), "arm_pose"),
                                 _source(bias.get_coeffs(), _inputs(variables), sizes, "arm_bias"))


def _arm_expressions(plant, joints, tip, q, v1, v2, p_EP, g_B):
    """The rows of :meth:`ArmFunction.__call__` as Expressions of the symbolic ``plant`` of one
    arm; ``joints`` in the order of q, v1, v2 (n each); ``tip`` the end-effector FrameIndex."""
    context, zero = plant.CreateDefaultContext(), _expressions(np.zeros(len(joints)))
    columns = [joint.velocity_start() for joint in joints]
    plant.SetPositions(context, _placed(q, [joint.position_start() for joint in joints]))
    no_forces = MultibodyForces_[Expression](plant)
    plant.SetVelocities(context, zero)
    a = plant.CalcInverseDynamics(context, _placed(v1, columns), no_forces)  # M v1
    # -tau_g, linear in g_B: the inverse dynamics at rest under gravity along each axis. (Drake's
    # symbolic CalcGravityGeneralizedForces is equal but takes minutes for a spatial arm.)
    g = zero
    for axis in range(3):
        plant.mutable_gravity_field().set_gravity_vector(np.eye(3)[axis])
        gravity = MultibodyForces_[Expression](plant)
        plant.CalcForceElementsContribution(context, gravity)
        g = g + g_B[axis] * plant.CalcInverseDynamics(context, zero, gravity)[columns]
    plant.SetVelocities(context, _placed(v1, columns))
    b = plant.CalcInverseDynamics(context, _placed(v2, columns), no_forces)  # M v2 + C(q, v1) v1
    J, p_BP = _point_rows(plant, context, plant.get_frame(tip), p_EP, columns)
    return np.concatenate([a[columns], b[columns], g, J, p_BP])


def _point_rows(plant, context, frame, p_EP, columns):
    """The Jacobian (rows [w; v], row-major over the joints' ``columns``) and the position of the
    point P of ``frame`` at p_EP, in the symbolic ``plant``'s world (the arm's base): two
    flat arrays of Expressions (6 n,) and (3,)."""
    world = plant.world_frame()
    J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame, p_EP, world, world)
    return J[:, columns].ravel(), plant.CalcPointsPositions(context, frame, p_EP.reshape(3, 1), world).ravel()


def _expressions(values):
    return np.array([Expression(value) for value in values], dtype=object)


def _placed(values, indices):
    """``values`` at ``indices`` of a vector of Expressions (zero elsewhere)."""
    vector = _expressions(np.zeros(len(indices)))
    vector[indices] = values
    return vector


def _leaf(e):
    """A float, a Variable's id or an ExpressionKind: what ``e`` is at a glance."""
    if not isinstance(e, Expression):
        return float(e)
    kind = e.get_kind()
    return (float(e.Evaluate()) if kind == ExpressionKind.Constant else
            e.Unapply()[1][0].get_id() if kind == ExpressionKind.Var else kind)


_UNARY = {"Sin": "np.sin", "Cos": "np.cos", "Tan": "np.tan", "Asin": "np.arcsin", "Acos": "np.arccos",
          "Atan": "np.arctan", "Sinh": "np.sinh", "Cosh": "np.cosh", "Tanh": "np.tanh", "Exp": "np.exp",
          "Log": "np.log", "Sqrt": "np.sqrt", "Abs": "np.abs", "Ceil": "np.ceil", "Floor": "np.floor"}
_BINARY = {"Div": "({} / {})", "Pow": "({} ** {})", "Atan2": "np.arctan2({}, {})",
           "Min": "np.minimum({}, {})", "Max": "np.maximum({}, {})"}


def _literal(value):
    return f"({value!r})" if value < 0 else repr(value)


def _source(outputs, inputs, arguments, name="arm_terms"):
    """Straight-line numpy source of ``def <name>(<arguments>, out)``: out[i] = outputs[i].

    ``inputs`` names each Variable by its id ("q0" is row 0 of argument q). Each distinct
    subexpression is computed once: Drake's expressions are recognised by ``EqualTo`` (among
    those of the same kind and leaves), the generated lines by their text.
    """
    lines = [f"def {name}({', '.join(arguments)}, out):"]
    lines += [f"    {name}{k} = {name}[{k}]" for name, count in arguments.items() for k in range(count)]
    seen, names = {}, {}  # signature -> [(Expression, name)]; code -> name

    def line(code):
        if code not in names:
            names[code] = f"t{len(lines)}"
            lines.append(f"    {names[code]} = {code}")
        return names[code]

    def scaled(factors):
        """(c, name) with c * name the product of ``factors``, c their constant (kept out of the line)."""
        constant = 1.0
        if not isinstance(factors[0], Expression):
            constant, factors = float(factors[0]), factors[1:]
        factors = [emit(f) for f in factors]
        return constant, factors[0] if len(factors) == 1 else line(" * ".join(factors))

    def compute(kind, args):
        if kind == "Mul":
            c, name = scaled(args)
            return name if c == 1.0 else f"-{name}" if c == -1.0 else f"{c!r} * {name}"
        if kind == "Add":  # c0 + sum c_i t_i, a positive term first (no leading negation)
            terms = [(arg, None) if not isinstance(arg, Expression) else scaled(arg.Unapply()[1])
                     if arg.get_kind() == ExpressionKind.Mul else (1.0, emit(arg)) for arg in args]
            terms = sorted((t for t in terms if t[1] is not None or t[0] != 0.0), key=lambda t: t[0] < 0)
            code = ""
            for c, name in terms:
                term = f"{abs(c)!r}" if name is None else name if c in (1.0, -1.0) else f"{abs(c)!r} * {name}"
                code += (" - " if c < 0 else " + ") + term
            return code[3:] if code.startswith(" + ") else "-" + code[3:]
        args = [emit(arg) for arg in args]
        if kind in _UNARY:
            return f"{_UNARY[kind]}({args[0]})"
        if kind in _BINARY:
            return _BINARY[kind].format(*args)
        raise CmmsError(f"symbolic coefficients: no numpy form of a {kind} expression")

    def emit(e):
        """The name (or literal) of ``e``'s value in the generated code."""
        if not isinstance(e, Expression):
            return _literal(float(e))
        kind = e.get_kind()
        if kind == ExpressionKind.Constant:
            return _literal(float(e.Evaluate()))
        if kind == ExpressionKind.Var:
            return inputs[e.Unapply()[1][0].get_id()]
        # Drake's Expression has no Python hash (and its C++ hash walks the whole tree): look e up
        # among the expressions of its kind and leaves by EqualTo, immediate for a shared cell.
        args = e.Unapply()[1]
        key = (kind, tuple(_leaf(arg) for arg in args))
        for other, name in seen.get(key, ()):
            if other.EqualTo(e):
                return name
        name = line(compute(kind.name, args))
        seen.setdefault(key, []).append((e, name))
        return name

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 20000))
    try:
        results = [emit(e) for e in outputs]
    finally:
        sys.setrecursionlimit(limit)
    lines += [f"    out[{i}] = {result}" for i, result in enumerate(results)]
    return "\n".join(lines) + "\n"


class SymbolicCoefficients:
    """Vectorized :class:`~cmms_drake.dynamics.DynamicsCoefficients` terms of a system's plant.

    Args:
        system: a :class:`~cmms_drake.system.CooperativeSystem` (or a paper Scenario).
        model: its :class:`~cmms_drake.model.CmmsModel`, the object a free body, or that
            plant's :class:`~cmms_drake.layout.PlantLayout` (default: the system's remembered
            :func:`~cmms_drake.layout.plant_layout`, its plant built only if none is remembered):
            where the arms' joints sit and how they are built. The object's mass and inertia
            and gravity are the system's.
        p_EP: each arm's point P in its end-effector frame E whose Jacobian J_i is, (K,) of
            shape (3,), m; default the object's origin O (rigid contact) or E's origin (soft).

    Attributes:
        functions: each arm's :class:`ArmFunction` (shared between arms of one structure).
    """

    def __init__(self, system, model=None, p_EP=None):
        self.system = as_system(system)
        K = self.system.num_arms
        #: The :class:`~cmms_drake.layout.PlantLayout` the terms are placed by.
        if model is not None and not isinstance(model, (CmmsModel, PlantLayout)):
            raise CmmsError(f"model must be a cmms_drake.CmmsModel or PlantLayout, got {type(model).__name__}")
        self.layout = (plant_layout(self.system)[0] if model is None else
                       model if isinstance(model, PlantLayout) else PlantLayout.of(model, self.system))
        if self.layout.welded_to is not None:
            raise CmmsError("symbolic coefficients need the object as a free body (not welded to an arm)")
        self._soft = self.system.contact == "soft"
        if p_EP is None:
            p_EP = [np.zeros(3) if self._soft else arm.grasp.translation() for arm in self.system.arms]
        self._p_EP = np.array(p_EP, dtype=float).reshape(K, 3)
        self.slices = self.layout.slices
        self._arm_v = self.layout.velocity_indices()
        self._bar_v = self.layout.object_velocities()
        gravity = np.array(self.system.gravity, dtype=float)
        self.functions, self._bases, self._structures = [], [], []
        for k, arm in enumerate(self.system.arms):
            structure = self.layout.structure(k)
            self._structures.append(structure)
            self.functions.append(_arm_function(arm, *structure, _generate))
            X_WB = self.layout.base_pose(k)
            self._bases.append((X_WB.rotation().matrix(), X_WB.translation(),
                                X_WB.rotation().inverse().multiply(gravity)))
        self._groups = []  # (function, arms, joint columns (arms, n), p_EP and g_B (3, arms, 1))
        for function in {id(f): f for f in self.functions}.values():
            arms = [k for k in range(K) if self.functions[k] is function]
            columns = np.array([np.arange(self.slices[k].start, self.slices[k].stop) for k in arms])
            self._groups.append((function, arms, columns, self._p_EP[arms].T[:, :, None],
                                 np.array([self._bases[k][2] for k in arms]).T[:, :, None]))
        inertia = self.system.object.spatial_inertia()  # (about O, its centre of mass)
        self._mass, self._inertia = inertia.get_mass(), inertia.CalcRotationalInertia().CopyToFullMatrix3()
        self._gravity = gravity

    def arm_kinematics(self, k, X_EO):
        """Arm k's generated kinematics in the world, the object held at X_EO (a
        ``RigidTransform``) in its end-effector frame: a :class:`PlacedArmKinematics`
        (generated on first use per arm structure)."""
        K = self.system.num_arms
        k = check_count(k, 0, f"the arm index k must be a whole number in [0, {K})")
        if k >= K:
            raise CmmsError(f"the arm index k must be a whole number in [0, {K}), got {k}")
        if not isinstance(X_EO, RigidTransform):
            raise CmmsError(f"X_EO must be a RigidTransform, got {type(X_EO).__name__}")
        function = _arm_function(self.system.arms[k], *self._structures[k], _generate_kinematics)
        R_WB, p_WB, _ = self._bases[k]
        return PlacedArmKinematics(function, RigidTransform(RotationMatrix(R_WB), p_WB), X_EO)

    def compile(self):
        """Compile these arms' generated functions with numba (:meth:`GeneratedFunction.compile`):
        their terms, and their kinematics where a continuation IK asked for them."""
        for k in range(self.system.num_arms):
            self.functions[k].compile()
            with _LOCK:
                kinematics = _CACHE.get((_generate_kinematics, self._structures[k][0]))
            if kinematics is not None:
                kinematics.compile()

    @classmethod
    def of(cls, dynamics):
        """The coefficients of a :class:`~cmms_drake.dynamics.PathDynamics` (its layout and points)."""
        return cls(dynamics.system, dynamics.layout, dynamics._p_EP)

    def evaluate(self, q, R, p, V1, V2):
        """The :class:`CoefficientArrays` at m points.

        Args:
            q: the arms' joint positions, stacked (arm 1's first), shape (m, n), rad (or m).
            R, p: the object's pose X_WO, shapes (m, 3, 3) and (m, 3) (m).
            V1, V2: d(v)/ds and d^2(v)/ds^2 of the plant's generalized velocities, shape (m, nv).
        """
        q, R, p, V1, V2 = (np.asarray(x, dtype=float) for x in (q, R, p, V1, V2))
        m, K = q.shape[0], self.system.num_arms
        a, b, g = (np.empty_like(q) for _ in range(3))
        J, points = [None] * K, np.empty((m, K, 3))
        for function, arms, columns, p_EP, g_B in self._groups:  # arms of one structure in one call
            n = function.num_joints
            inputs = [np.ascontiguousarray(x[:, c].transpose(2, 1, 0)) for x, c in
                      ((q, columns), (V1, self._arm_v[columns]), (V2, self._arm_v[columns]))]
            out = function(*inputs, p_EP, g_B)  # (9 n + 3, arms, m)
            for i, k in enumerate(arms):
                R_WB, p_WB, _ = self._bases[k]
                s = self.slices[k]
                a[:, s], b[:, s], g[:, s] = out[:n, i].T, out[n:2 * n, i].T, out[2 * n:3 * n, i].T
                J[k], points[:, k] = _in_world(R_WB, p_WB, out[3 * n:9 * n, i], out[9 * n:, i], n)
        if self._soft:
            B = np.tile(np.eye(6), (m, K, 1, 1))
            r = points - p[:, None]
            B[..., 0, 4], B[..., 0, 5], B[..., 1, 3] = -r[..., 2], r[..., 1], r[..., 2]
            B[..., 1, 5], B[..., 2, 3], B[..., 2, 4] = -r[..., 0], -r[..., 1], r[..., 0]
        else:
            B = np.broadcast_to(np.eye(6), (m, K, 6, 6))  # read-only, as PathDynamics shares one B
        H, c_v, c_g = self.object_terms(R, V1[:, self._bar_v], V2[:, self._bar_v])
        return CoefficientArrays(a, b, g, tuple(J), B, H, c_v, c_g, points)

    def object_terms(self, R, V1, V2):
        """H, c_v, c_g (each (m, 6)) of the free object from its orientation R (m, 3, 3) and its
        velocity's s-derivatives V1, V2 (m, 6: [w; v] in the world) (:func:`_object_moments`)."""
        R, V1, V2 = (np.ascontiguousarray(x, dtype=float) for x in (R, V1, V2))
        return _object_terms(R, V1, V2, self._inertia, self._mass, self._gravity)

    def path_wrenches(self, R, V1, V2, frames, sdot, sddot):
        """Lambda P (m, 6), eq. (6) and (8): the wrench P = H sddot + c_v sdot^2 + c_g the
        object needs at m points, in their path frames (rows f_t, f_n, f_b, m_t, m_n, m_b), from
        its orientations R (m, 3, 3), V1, V2 as in :meth:`object_terms`, the path frames (m, 3,
        3; rows e_t, e_n, e_b) and the motion sdot (1/s), sddot (1/s^2), each (m,) (one compiled
        pass: what the internal-force check at a plan's samples asks, thousands of points)."""
        R, V1, V2, frames, sdot, sddot = (np.ascontiguousarray(x, dtype=float) for x in (R, V1, V2, frames, sdot, sddot))
        return _path_wrenches(R, V1, V2, frames, self._inertia, self._mass, self._gravity, sdot, sddot)


@njit(cache=True, error_model="numpy")
def _object_moments(R, V1, V2, inertia):
    """The object's moments (m, 3, 2) I_W w' and I_W w'' + w' x I_W w' at m points, from its
    orientations R (m, 3, 3), V1, V2 (m, 6: [w; v] in the world, their s-derivatives) and its
    inertia I_O (3, 3) about its centre of mass: in O, w_O = R^T w and h = I_O w_O; in the world,
    I_W w = R h and w x I_W w = R (w_O x h). (Compiled: numpy's matrix products of 3 x 3 stacks
    cost 30 ns a matrix, the most of a plan's internal-force check at its samples.)"""
    moments, w, h = np.empty((R.shape[0], 3, 2)), np.empty((3, 2)), np.empty((3, 2))
    for k in range(R.shape[0]):
        for i in range(3):
            w[i, 0] = R[k, 0, i] * V1[k, 0] + R[k, 1, i] * V1[k, 1] + R[k, 2, i] * V1[k, 2]
            w[i, 1] = R[k, 0, i] * V2[k, 0] + R[k, 1, i] * V2[k, 1] + R[k, 2, i] * V2[k, 2]
        for i in range(3):
            for c in range(2):
                h[i, c] = inertia[i, 0] * w[0, c] + inertia[i, 1] * w[1, c] + inertia[i, 2] * w[2, c]
        h[0, 1] += w[1, 0] * h[2, 0] - w[2, 0] * h[1, 0]  # w' x I w', in O
        h[1, 1] += w[2, 0] * h[0, 0] - w[0, 0] * h[2, 0]
        h[2, 1] += w[0, 0] * h[1, 0] - w[1, 0] * h[0, 0]
        for i in range(3):
            for c in range(2):
                moments[k, i, c] = R[k, i, 0] * h[0, c] + R[k, i, 1] * h[1, c] + R[k, i, 2] * h[2, c]
    return moments


@njit(cache=True, error_model="numpy")
def _object_terms(R, V1, V2, inertia, mass, gravity):
    """:meth:`SymbolicCoefficients.object_terms`: H, c_v, c_g (m, 6), the moments of
    :func:`_object_moments` and the forces m v', m v'' and -m g."""
    moments = _object_moments(R, V1, V2, inertia)
    H, c_v, c_g = np.empty((R.shape[0], 6)), np.empty((R.shape[0], 6)), np.zeros((R.shape[0], 6))
    for k in range(R.shape[0]):
        for i in range(3):
            H[k, i], c_v[k, i] = moments[k, i, 0], moments[k, i, 1]
            H[k, 3 + i], c_v[k, 3 + i], c_g[k, 3 + i] = mass * V1[k, 3 + i], mass * V2[k, 3 + i], -mass * gravity[i]
    return H, c_v, c_g


@njit(cache=True, error_model="numpy")
def _path_wrenches(R, V1, V2, frames, inertia, mass, gravity, sdot, sddot):
    """:meth:`SymbolicCoefficients.path_wrenches` (m, 6) with the object's inertia I_O (3, 3)
    about its centre of mass, its mass (kg) and gravity (3,), m/s^2: P in the order of
    operations of :func:`~cmms_drake.dynamics.required_wrench`, Lambda P in that of the einsum
    over Lambda's (m, 6, 6) it stands for."""
    H, c_v, c_g = _object_terms(R, V1, V2, inertia, mass, gravity)
    out, P = np.empty((R.shape[0], 6)), np.empty(6)
    for k in range(R.shape[0]):
        u, x = sddot[k], sdot[k] * sdot[k]
        for i in range(6):
            P[i] = H[k, i] * u + c_v[k, i] * x + c_g[k, i]
        for i in range(3):  # Lambda = [[0, E], [E, 0]], E the frame's rows: forces first
            e0, e1, e2 = frames[k, i, 0], frames[k, i, 1], frames[k, i, 2]
            # (Lambda P as numpy's einsum sums its six terms: the even and the odd ones apart)
            out[k, i] = (((0.0 + 0.0 * P[0]) + 0.0 * P[2]) + e1 * P[4]) + (((0.0 + 0.0 * P[1]) + e0 * P[3]) + e2 * P[5])
            out[k, 3 + i] = (((0.0 + e0 * P[0]) + e2 * P[2]) + 0.0 * P[4]) + (((0.0 + e1 * P[1]) + 0.0 * P[3]) + 0.0 * P[5])
    return out
