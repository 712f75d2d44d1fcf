"""Joint paths of one general arm holding the object, by inverse kinematics and continuation in s.

The arm's end-effector frame E holds the object frame O rigidly at X_EO, so along an object path
X_WO(s) the arm must put E at X_WE(s) = X_WO(s) X_EO^-1. :class:`ContinuationJointPath` finds the
arm's joint path q(s) (n joint positions, rad or m) and its exact s-derivatives:

- at s = 0 by Drake's ``InverseKinematics`` (position and orientation of E, the plant's joint
  limits, a quadratic cost to a nominal configuration; SNOPT, Drake's default for it), refined by
  Newton's method on the 6-D pose error e = [log(R_WO R_WO(q)^T); p_WO - p_WO(q)] (rad, m, world)
  to |e| <= 1e-12;
- along s by continuation over uniform samples: a predictor from the previous sample (Taylor's
  q + q' h + q'' h^2 / 2; an RK4 step for redundant arms) and a Newton corrector to
  |e| <= 1e-12, the step halved where the corrector fails (down to 1e-9 in s);
- at any s by the same predictor from the nearest sample and the same corrector.

J is the spatial-velocity Jacobian of the point of E at O (world frame, with respect to the
arm's velocities, which are its q-dots: revolute and prismatic joints), so J q' = V and
J q'' = A - Jdot q' with V, A the object's [w; p'] and [w'; p''] (see
:mod:`cmms_drake.pose_path`). The task rank r is J's generic rank: 6 for a spatial arm, 3 for a
planar arm in its plane. q' = J^+ V and q'' = J^+ (A - Jdot q') are exact (J^+ = J^-1, by LU, for
six joints of a spatial task); a V or A outside J's range (a motion the arm cannot make) is an
:class:`~cmms_drake.errors.UnreachableError`.

Redundant arms (n > r) follow the minimum-norm rates: q(s) solves the ODE q' = J^+(q) V(s) from
the inverse-kinematics solution at s = 0, and q'' is that q'(s)'s true s-derivative,
q'' = J^+ (A - Jdot q') + (I - J^+ J) (dJ^+/ds) V = J^+ (A - Jdot q') + (I - J^+ J) (dJ/ds)^T J^+T q'
(dJ/ds from Drake's AutoDiffXd plant, positions seeded with the derivative q').
The samples are RK4 steps of that ODE, each followed by minimum-norm Newton steps that remove the
pose drift (any s is one RK4 step from its nearest sample, then the same correction). The
correction keeps the pose exact but not the self-motion: the samples differ from the analytic ODE
solution by the integrator's O(h^4) drift along the null space of J (h the sample spacing), and
the joint path has jumps of O(h^5) halfway between samples.

The joint limits are honoured by the start IK and checked at the samples (not between them).

The march (the start IK and the samples, or the problem it found) is deterministic, and it is
remembered: per the arm's kinematics as it sees them (the pose and Jacobian of the held point at
seeded configurations, its limits and place in its plant), X_EO, nominal configuration, sample
count, name and the path's poses and derivatives at the samples and halfway between; and it is
reused only where the path gives the same values at every s the march evaluated it (between the
samples too, where it searched). A new payload or set of torque limits of the same arms along the
same path, in a plant of its own, so takes the samples the march would find again without marching
(hundreds of milliseconds for a 6-joint arm). :func:`clear_marches` forgets them. The start IK
bounds the arm's own joints by their limits (the other arms' stay at their default positions,
whatever their limits).

Singularities: sigma_r / sigma_1 (the r-th and the largest singular values of J) must stay above
:data:`SINGULARITY_THRESHOLD` everywhere. Between samples a drop towards zero is found where the
sampled ratio has a local minimum that extrapolates towards zero, or where det J changes sign
(n = r); a golden-section search locates the lowest point to 1e-9 in s.
"""

import hashlib
import threading
from typing import NamedTuple

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable, ModelInstanceIndex
from pydrake.solvers import Solve

from cmms_drake import square_solves
from cmms_drake.errors import CmmsError, UnreachableError, check_count, plain
from cmms_drake.pose_path import as_pose_path

#: sigma_r / sigma_1 below this is a singular arm. Above it J's condition number is < 1e6, so the
#: 1e-12 pose tolerance still fixes q to ~1e-12 / sigma_r and q', q'' keep ~10 digits, and J's
#: range is sharp enough for the 1e-9 range test. A singularity that the path crosses, located to
#: 1e-9 in s, shows a ratio of ~1e-9 or less; a pose leaving the reach makes the corrector fail
#: (ratio ~1e-5 where it stops). Both lie far below near-misses, which the planner handles slowly.
SINGULARITY_THRESHOLD = 1e-6
#: |[rotation error (rad); position error (m)]| the Newton corrector must reach.
POSE_TOLERANCE = 1e-12
#: |y - J J^+ y| <= RANGE_TOLERANCE (1 + |y|): y (V or A - Jdot q') is in J's range.
RANGE_TOLERANCE = 1e-9
#: singular values above this fraction of the largest count toward the generic task rank.
RANK_TOLERANCE = 1e-9
#: joint limits may be passed by this much (rad or m): the start IK solver's tolerance.
LIMIT_TOLERANCE = 1e-6
#: the start IK's position (m) and orientation (rad) tolerance, before Newton's refinement.
IK_TOLERANCE = 1e-6
#: random restarts of the start IK after the nominal (or default) guess fails.
IK_RESTARTS = 5
MAX_NEWTON_ITERATIONS = 15
#: the corrector may move no joint farther than this from its prediction (rad or m): a larger
#: move is a jump to another branch and counts as a failure (the step is halved).
MAX_CORRECTION = 0.1
#: the shortest continuation step in s before the path counts as lost.
MIN_STEP = 1e-9
#: where the golden-section search for a singularity stops, in s.
SEARCH_TOLERANCE = 1e-9
#: From this many configurations at once the generated kinematics answers (one call of its
#: straight-line numpy code costs about as much as ten of the plant's point by point).
GENERATED_POINTS = 16
_ALLOWED_JOINTS = ("revolute", "prismatic", "weld")
_KV = JacobianWrtVariable.kV


class _Lost(Exception):
    """The corrector fails beyond ``s`` (float) with pose residual ``residual`` and singularity
    margin ``margin`` at the last point reached."""

    def __init__(self, s, residual, margin):
        super().__init__(s)
        self.s, self.residual, self.margin = s, residual, margin


class _Points(NamedTuple):
    """Joint path at m values of s: s (m,); q, dq, ddq (m, n); margin sigma_r / sigma_1 (m,);
    sign (m,) of det(U0^T J) (0 for redundant arms)."""

    s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    margin: np.ndarray
    sign: np.ndarray


class _March(NamedTuple):
    """What a :class:`ContinuationJointPath` keeps of its march: the task rank and redundancy,
    U0 (6, r) (None if the start failed), the samples (read-only; None if the start failed), the
    message of the problem found (None: the arm follows the whole path) and every s at which the
    march evaluated the path (sorted, unique)."""

    rank: int
    redundant: bool
    basis: object
    samples: object
    problem: object
    seen: object


class _Recorded:
    """A path whose evaluations are recorded: ``s``, the arrays of s it was asked for."""

    def __init__(self, path):
        self.path, self.s = path, []

    def evaluate_many(self, s):
        self.s.append(np.array(s, dtype=float).ravel())
        return self.path.evaluate_many(s)


def _digest(*arrays):
    """A digest (32 bytes) of ``arrays``' values."""
    digest = hashlib.blake2b(digest_size=32)
    for array in arrays:
        digest.update(np.ascontiguousarray(array, dtype=float).tobytes())
    return digest.digest()


def _seen_digest(path, seen):
    """The digest of ``path``'s poses and derivatives at the s ``seen``, None if it fails there."""
    try:
        return _digest(*path.evaluate_many(seen))
    except CmmsError:
        return None


#: Marches remembered (the oldest forgotten first): a new payload or set of limits of arms seen
#: before, along the same path, does not march again.
MAX_MARCHES = 64
_MARCHES, _MARCHES_LOCK = {}, threading.Lock()


def _remembered_march(key, march, path):
    """The :class:`_March` remembered for ``key`` if ``path`` gives the values it gave at every s
    the march evaluated it (so that marching again would see what the march saw: it is
    deterministic), else ``march()``'s, remembered (thread-safe; threads asking at once may each
    march). None as a key is never remembered."""
    if key is None:
        return march()
    with _MARCHES_LOCK:
        known = _MARCHES.get(key)
    if known is not None and _seen_digest(path, known[0].seen) == known[1]:
        return known[0]
    march = march()
    for array in (march.basis, march.seen, *(march.samples or ())):
        if array is not None:
            array.setflags(write=False)
    seen = _seen_digest(path, march.seen)
    with _MARCHES_LOCK:
        if key not in _MARCHES and len(_MARCHES) >= MAX_MARCHES:
            del _MARCHES[next(iter(_MARCHES))]
        _MARCHES[key] = (march, seen)
    return march


def clear_marches():
    """Forget every remembered march."""
    with _MARCHES_LOCK:
        _MARCHES.clear()


def _take(parts, index):
    """The NamedTuple of arrays ``parts`` at ``index`` (along the first axis)."""
    return type(parts)(*(part[index] for part in parts))


def _join(points):
    """The _Points of a list of _Points, concatenated."""
    return _Points(*(np.concatenate(parts) for parts in zip(*points)))


def _driven(steps, kinematics):
    """What the generator ``steps`` returns, each of its requests (a method's name of
    :class:`_ArmKinematics` and its arguments) answered by ``kinematics``.

    The joint path's evaluation is written as such steps so that :func:`evaluate_together` can
    step several arms at once and answer their requests together.
    """
    answer = None
    while True:
        try:
            request = steps.send(answer)
        except StopIteration as done:
            return done.value
        answer = _answer(kinematics, request)


def _answer(kinematics, request):
    """``kinematics``' answer to ``request`` (name, *arguments)."""
    name, *arguments = request
    return getattr(kinematics, name)(*arguments)


def evaluate_together(arm_paths, s):
    """``[arm.evaluate_many(s) for arm in arm_paths]``, the :class:`ContinuationJointPath` among them
    stepped together: the Newton steps' poses and Jacobians and the bias accelerations of arms
    of one structure, where generated kinematics answer, are asked in one call of their
    function for all those arms (numpy's dispatch of its thousands of operations is paid once,
    not once an arm). The same values as one arm after the other; the error raised is that of
    the first arm (in order) that fails, as then.
    """
    results, errors, steps = {}, {}, {}
    for k, arm in enumerate(arm_paths):
        if isinstance(arm, ContinuationJointPath):
            steps[k] = arm._evaluation(s)
        else:
            try:
                results[k] = arm.evaluate_many(s)
            except Exception as error:  # (raised below if no arm before it fails)
                errors[k] = error
    answers = dict.fromkeys(steps)
    while steps:
        requests = {}
        for k in list(steps):
            try:
                requests[k] = steps[k].send(answers[k])
            except StopIteration as done:
                results[k] = done.value
                del steps[k]
            except Exception as error:
                errors[k] = error
                del steps[k]
        answers = _answers(requests, {k: arm_paths[k]._kinematics for k in requests})
    if errors:
        raise errors[min(errors)]
    return [results[k] for k in range(len(arm_paths))]


def _answers(requests, kinematics):
    """The answers to the arms' ``requests`` (arm -> request), each arm's ``kinematics``
    (arm -> _ArmKinematics): those its generated kinematics would answer that share a function
    with another arm's in one call (:meth:`~cmms_drake.symbolic_dynamics.PlacedArmKinematics.together`),
    the others one by one."""
    shared = {}
    for k, request in requests.items():
        generated = kinematics[k].generated_for(request)
        key = (k,) if generated is None else (request[0], id(generated.function))
        shared.setdefault(key, []).append((k, generated))
    answers = {}
    for arms in shared.values():
        if len(arms) == 1:
            k = arms[0][0]
            answers[k] = _answer(kinematics[k], requests[k])
            continue
        placed = [generated for _, generated in arms]
        values = type(placed[0]).together(requests[arms[0][0]][0], placed, [requests[k][1:] for k, _ in arms])
        answers.update((k, value) for (k, _), value in zip(arms, values))
    return answers


class _Task(NamedTuple):
    """SVDs of m task Jacobians J (m, 6, n) truncated to rank r: J ~ U diag(S) V^T."""

    J: np.ndarray
    U: np.ndarray
    S: np.ndarray
    V: np.ndarray
    sigma_max: np.ndarray

    @classmethod
    def of(cls, J, rank):
        U, S, Vt = np.linalg.svd(J)
        return cls(J, U[:, :, :rank], S[:, :rank], np.swapaxes(Vt[:, :rank], 1, 2), S[:, 0])

    def solve(self, x):
        """Minimum-norm J^+ x for x (m, 6): shape (m, n)."""
        return np.einsum("mnr,mr->mn", self.V, np.einsum("mir,mi->mr", self.U, x) / self.S)

    def solve_transposed(self, y):
        """J^+T y for y (m, n): shape (m, 6)."""
        return np.einsum("mir,mr->mi", self.U, np.einsum("mnr,mn->mr", self.V, y) / self.S)

    def null_part(self, y):
        """(I - J^+ J) y for y (m, n)."""
        return y - np.einsum("mnr,mr->mn", self.V, np.einsum("mnr,mn->mr", self.V, y))

    def margin(self):
        """sigma_r / sigma_1, shape (m,)."""
        return self.S[:, -1] / self.sigma_max

    @staticmethod
    def margins(J):
        """sigma_r / sigma_1 (m,) of J (m, 6, n) of full rank r = min(6, n), without the SVD's
        vectors."""
        S = np.linalg.svd(J, compute_uv=False)
        return S[:, -1] / S[:, 0]

    def out_of_range(self, y):
        """|y - J J^+ y| / (1 + |y|) (the part of y (m, 6) outside J's range): shape (m,)."""
        inside = np.einsum("mir,mr->mi", self.U, np.einsum("mir,mi->mr", self.U, y))
        return np.linalg.norm(y - inside, axis=1) / (1.0 + np.linalg.norm(y, axis=1))


def _newton_steps(J, error, rank):
    """The minimum-norm steps J^+ e (m, n) for J (m, 6, n) of rank ``rank`` and e (m, 6): by LU
    where every J is square (J^+ = J^-1; cheaper than the SVD), else by :class:`_Task`."""
    factors = _square_factors(J, rank)
    return _Task.of(J, rank).solve(error) if factors is None else square_solves._solve(*factors, error)


def _square_factors(J, rank):
    """The LU factors of task Jacobians J (m, 6, n) (:func:`~cmms_drake.square_solves.factor`)
    where all are square of full rank ``rank``, else None: where one is singular to LU, or the
    arm is redundant, the SVD's route (its truncated inverse) answers."""
    if not J.shape[1] == J.shape[2] == rank:
        return None
    LU, swaps, singular = square_solves._factor(np.ascontiguousarray(J))
    return None if singular.any() else (LU, swaps)


def _rotation_log(R):
    """Angle-axis vectors (m, 3), rad, of the rotation matrices R (m, 3, 3)."""
    w = 0.5 * np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], -1)
    sine = np.linalg.norm(w, axis=1)
    cosine = 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0)
    angle = np.arctan2(sine, cosine)
    log = w * np.divide(angle, sine, out=np.ones_like(angle), where=sine > 0.0)[:, None]
    for i in np.flatnonzero(cosine < 0.0):  # past 90 degrees w loses the axis: ask Drake
        angle_axis = RotationMatrix(R[i]).ToAngleAxis()
        log[i] = angle_axis.angle() * angle_axis.axis()
    return log


def _pose_error(target, R, p):
    """e = [log(R_target R^T); p_target - p] (m, 6) in the world, rad and m."""
    rotation = _rotation_log(np.einsum("mij,mkj->mik", target.R, R))
    return np.column_stack([rotation, target.p - p])


class _ArmKinematics:
    """Pose and Jacobians of the point of E at O over one arm's joint positions (thread-safe).

    Args: see :class:`ContinuationJointPath`.
    """

    def __init__(self, plant, instance, frame, X_EO, name, generated=None):
        self.plant, self.instance, self.frame, self.name = plant, instance, frame, name
        self._generated = generated
        self.X_EO, self.p_EO = X_EO, X_EO.translation()
        self.context = plant.CreateDefaultContext()
        self.n = plant.num_positions(instance)
        self.positions = plant.GetPositionsFromArray(instance, np.arange(plant.num_positions())).astype(int)
        self.columns = plant.GetVelocitiesFromArray(instance, np.arange(plant.num_velocities())).astype(int)
        self.lower = plant.GetPositionLowerLimits()[self.positions]
        self.upper = plant.GetPositionUpperLimits()[self.positions]
        self.default = plant.GetPositions(self.context, instance)
        self.names = plant.GetPositionNames(instance, add_model_instance_prefix=False)
        self._lock = threading.Lock()
        self._check_welded()
        self._autodiff = None

    @property
    def generated(self):
        """Whether generated kinematics answer for many configurations at once."""
        return self._generated is not None

    @property
    def has_jacobian_rate(self):
        """Whether :meth:`enable_jacobian_rate` was called."""
        return self._autodiff is not None

    def _check_welded(self):
        J = self.plant.CalcJacobianSpatialVelocity(self.context, _KV, self.frame, self.p_EO,
                                                   self.plant.world_frame(), self.plant.world_frame())
        if np.any(np.delete(J, self.columns, axis=1) != 0.0):
            raise CmmsError(f"{self.name}: the end-effector frame moves with joints of other model "
                            "instances; the arm must be welded to the world")

    def enable_jacobian_rate(self):
        """Build the AutoDiffXd plant that :meth:`jacobian_rate` needs."""
        plant = self.plant.ToAutoDiffXd()
        self._autodiff = (plant, plant.CreateDefaultContext(), plant.get_frame(self.frame.index()))

    def generated_for(self, request):
        """The generated kinematics (a :class:`~cmms_drake.symbolic_dynamics.PlacedArmKinematics`)
        that answer ``request`` (a method's name and arguments), None where the plant does."""
        name, q, *_ = request
        return self._generated if name in ("pose_and_jacobian", "bias") and self._answers_generated(q) else None

    def _answers_generated(self, q):
        """Whether the generated kinematics answer for the configurations q (m, n)."""
        return self._generated is not None and len(q) >= GENERATED_POINTS

    def pose_and_jacobian(self, q):
        """X_WO of the held object and J at the m configurations q (m, n): R (m, 3, 3), p (m, 3),
        J (m, 6, n) (rad and m per unit joint motion)."""
        if self._answers_generated(q):
            return self._generated.pose_and_jacobian(q)
        plant, world = self.plant, self.plant.world_frame()
        m = len(q)
        R, p, J = np.empty((m, 3, 3)), np.empty((m, 3)), np.empty((m, 6, self.n))
        with self._lock:
            for i, q_i in enumerate(q):
                plant.SetPositions(self.context, self.instance, q_i)
                X_WO = self.frame.CalcPoseInWorld(self.context) @ self.X_EO
                R[i], p[i] = X_WO.rotation().matrix(), X_WO.translation()
                J[i] = plant.CalcJacobianSpatialVelocity(
                    self.context, _KV, self.frame, self.p_EO, world, world)[:, self.columns]
        return R, p, J

    def bias(self, q, dq):
        """Jdot q' = [alpha; a] of the point of E at O for v = q' (m, 6), per unit s^2."""
        if self._answers_generated(q):
            return self._generated.bias(q, dq)
        plant, world = self.plant, self.plant.world_frame()
        out = np.empty((len(q), 6))
        with self._lock:
            for i, (q_i, dq_i) in enumerate(zip(q, dq)):
                plant.SetPositions(self.context, self.instance, q_i)
                plant.SetVelocities(self.context, self.instance, dq_i)
                out[i] = plant.CalcBiasSpatialAcceleration(
                    self.context, _KV, self.frame, self.p_EO, world, world).get_coeffs()
        return out

    def jacobian_rate(self, q, dq):
        """dJ/ds = sum_k dJ/dq_k q'_k at q (m, n) moving at q' (m, n): shape (m, 6, n)."""
        plant, context, frame = self._autodiff
        out = np.empty((len(q), 6, self.n))
        with self._lock:
            for i, (q_i, dq_i) in enumerate(zip(q, dq)):
                plant.SetPositions(context, self.instance, InitializeAutoDiff(q_i, dq_i[:, None]).ravel())
                J = plant.CalcJacobianSpatialVelocity(context, _KV, frame, self.p_EO,
                                                      plant.world_frame(), plant.world_frame())
                out[i] = ExtractGradient(J[:, self.columns].ravel()).reshape(6, self.n)
        return out

    def random_configurations(self, count, rng):
        """``count`` configurations (count, n) within the limits (infinite ones read as +-pi)."""
        lower = np.where(np.isfinite(self.lower), self.lower, -np.pi)
        upper = np.where(np.isfinite(self.upper), self.upper, np.pi)
        return rng.uniform(lower, upper, size=(count, self.n))


class ContinuationJointPath:
    """The joint path q(s), q'(s), q''(s) of one arm holding the object at X_EO along ``path``.

    Args:
        plant: a finalized float ``MultibodyPlant`` holding the arm welded to the world (other
            arms and a free object may be in it; they stay at their default positions).
        instance: the arm's ``ModelInstanceIndex``.
        end_effector_frame: a ``Frame`` of that instance: E.
        X_EO: the object frame in E, a ``RigidTransform``.
        path: a :class:`~cmms_drake.pose_path.PosePath` (or a planar ObjectPath).
        nominal_positions: shape (n,) in ``plant.GetPositions(context, instance)`` order, or None:
            the start IK's initial guess (moved inside the joint limits; random restarts follow if
            SNOPT fails from it) and the configuration it stays closest to, which chooses the
            elbow or wrist branch among those within the limits. Required for redundant arms;
            None starts from the plant's default positions, without a cost.
        name: the arm's name in messages, e.g. "arm 2".
        num_samples: continuation samples, uniform in s (>= 2).
        kinematics: None, or the same arm's pose, Jacobian and bias acceleration generated from
            Drake's symbolic plant (:meth:`~cmms_drake.symbolic_dynamics.SymbolicCoefficients.arm_kinematics`),
            which then answers for many configurations at once (the plant, point by point, for
            fewer than :data:`GENERATED_POINTS`).

    Raises:
        CmmsError: bad inputs, or the arm redundant without a nominal configuration.
        UnreachableError: (naming the arm and s) the start pose is out of reach, the continuation
            loses the path, the path passes a singularity or a joint limit, or it asks a motion
            outside J's range.
    """

    def __init__(self, plant, instance, end_effector_frame, X_EO, path, nominal_positions, name,
                 num_samples=201, kinematics=None):
        self.name = _check_name(name)
        _check_plant(plant, instance, end_effector_frame, self.name)
        if not isinstance(X_EO, RigidTransform):
            raise CmmsError(f"{self.name}: X_EO must be a RigidTransform, got {type(X_EO).__name__}")
        self._num_samples = check_count(num_samples, 2,
                                        f"{self.name}: num_samples must be a whole number >= 2")
        self._path = as_pose_path(path)
        self._kinematics = _ArmKinematics(plant, instance, end_effector_frame, X_EO, self.name,
                                          _check_kinematics(kinematics, plant.num_positions(instance), self.name))
        nominal = self._check_nominal(nominal_positions)
        probed = self._kinematics.pose_and_jacobian(self._probes(nominal))
        march = _remembered_march(self._march_key(nominal, probed), lambda: self._marched(nominal, probed[2]),
                                  self._path)
        self._rank, self._redundant, self._basis, self._samples, problem, _ = march
        if self._redundant and not self._kinematics.has_jacobian_rate:
            self._kinematics.enable_jacobian_rate()
        if problem is not None:
            raise UnreachableError(problem)

    def _marched(self, nominal, J):
        """The :class:`_March` from the start IK over the samples (the problem found, if any),
        with every s at which it evaluated the path; J: the task Jacobians at :meth:`_probes`."""
        path, self._path = self._path, _Recorded(self._path)
        try:
            march = self._marched_along(nominal, J)
        finally:
            recorded, self._path = self._path, path
        return march._replace(seen=np.unique(np.concatenate(recorded.s)) if recorded.s else np.zeros(0))

    def _marched_along(self, nominal, J):
        self._rank = self._generic_rank(J)
        self._redundant = self.num_positions > self._rank
        if self._redundant:
            if nominal is None:
                raise CmmsError(f"{self.name} is redundant ({self.num_positions} joints for a task of "
                                f"rank {self._rank}): it needs nominal_positions")
            self._kinematics.enable_jacobian_rate()
        self._basis = None
        try:
            self._samples, lost = self._march(self._start(nominal))
        except UnreachableError as error:  # the start, or a motion outside J's range on the way
            return _March(self._rank, self._redundant, self._basis, None, str(error), None)
        problems = [self._lost_problem(lost), self._singularity_problem(), self._limit_problem()]
        found = [problem for problem in problems if problem is not None]
        return _March(self._rank, self._redundant, self._basis, self._samples, min(found)[1] if found else None,
                      None)

    def _march_key(self, nominal, probed):
        """A first key of the march, hashable (None if the path cannot be evaluated: the march
        names where): the arm's kinematics as the march sees them (``probed``: the pose and
        Jacobian of the held point at :meth:`_probes`; its limits, its place and the plant's
        default positions), X_EO, the nominal, the samples, the name (in messages), whether
        generated kinematics answer, and the path's poses and derivatives at the samples and
        halfway between (a digest). :func:`_remembered_march` then checks the path at every s
        the march looked at."""
        kin = self._kinematics
        try:
            points = self._path.evaluate_many(np.linspace(0.0, 1.0, 2 * self._num_samples - 1))
        except CmmsError:
            return None
        digest = _digest(*points, *probed, kin.X_EO.GetAsMatrix34(), kin.lower, kin.upper,
                         kin.plant.GetPositions(kin.context), kin.positions)
        return (digest, None if nominal is None else nominal.tobytes(), self._num_samples, self.name, kin.generated)

    @property
    def num_positions(self):
        """n, the arm's joint positions."""
        return self._kinematics.n

    @property
    def task_rank(self):
        """r, the generic rank of the task Jacobian (6 spatial, 3 planar)."""
        return self._rank

    @property
    def redundant(self):
        """True if n > r: the joint path follows the minimum-norm rates q' = J^+ V."""
        return self._redundant

    @property
    def sample_parameters(self):
        """The continuation samples' s, shape (num_samples,)."""
        return self._samples.s.copy()

    @property
    def sample_positions(self):
        """q at the continuation samples, shape (num_samples, n), rad or m."""
        return self._samples.q.copy()

    @property
    def singularity_margin(self):
        """sigma_r / sigma_1 of the task Jacobian at the samples, shape (num_samples,)."""
        return self._samples.margin.copy()

    def singularity_margin_at(self, s):
        """sigma_r / sigma_1 of the task Jacobian at the m values ``s`` (m,): shape (m,)."""
        return self._evaluate(self._parameters(s)).margin

    def evaluate_many(self, s):
        """The joint path at the m values ``s`` (m,) in [0, 1].

        Returns:
            (q, dq, ddq), each shape (m, n): q (rad or m) with |pose error| <= 1e-12, q' = J^+ V
            (per unit s) and q'' its exact s-derivative (per unit s^2).
        """
        return _driven(self._evaluation(s), self._kinematics)

    def _evaluation(self, s):
        """:meth:`evaluate_many` as steps (:func:`_driven`; :func:`evaluate_together` steps
        several arms' at once)."""
        points = yield from self._evaluating(self._parameters(s), False)
        return points.q, points.dq, points.ddq

    def evaluate(self, s):
        """(q, dq, ddq) at one ``s``, each shape (n,)."""
        return tuple(part[0] for part in self.evaluate_many([s]))

    def _parameters(self, s):
        try:
            s = np.array(s, dtype=float)
        except (TypeError, ValueError):
            raise CmmsError(f"path parameters s must be numbers, got {plain(s)}") from None
        if s.ndim != 1 or not np.all((s >= 0.0) & (s <= 1.0)):
            raise CmmsError(f"path parameters s must be a 1-D array of values in [0, 1], got {plain(s)}")
        return s

    def _check_nominal(self, nominal):
        if nominal is None:
            return None
        array = np.asarray(nominal)
        numbers = array.dtype.kind in "fiu" and array.shape == (self.num_positions,)
        if not numbers or not np.all(np.isfinite(array)):
            raise CmmsError(f"{self.name}: nominal_positions must be {self.num_positions} finite numbers, "
                            f"got {plain(nominal)}")
        return array.astype(float)

    def _probes(self, nominal):
        """The configurations (k, n) the task's generic rank is taken over: the default, 8 seeded
        random ones within the limits and the nominal (if given)."""
        kin = self._kinematics
        probes = [kin.default[None], kin.random_configurations(8, np.random.default_rng(0))]
        return np.concatenate(probes + ([] if nominal is None else [nominal[None]]))

    def _generic_rank(self, J):
        """J's largest rank over the task Jacobians J (k, 6, n) at :meth:`_probes`."""
        S = np.linalg.svd(J, compute_uv=False)
        rank = int(np.max(np.sum(S > RANK_TOLERANCE * S[:, :1], axis=1)))
        if rank == 0:
            raise CmmsError(f"{self.name}: the end-effector frame does not move with the arm's joints")
        return rank

    def _start(self, nominal):
        """The point at s = 0 from InverseKinematics and Newton; sets U0 (6, r), J's range there."""
        s = np.zeros(1)
        target = self._path.evaluate_many(s)
        q = self._inverse_kinematics(target, nominal)
        q, J, residual, ok = self._correct(q[None], target)
        if not ok[0]:
            raise UnreachableError(f"{self.name} cannot reach the object's pose at s = 0: Newton's method "
                                   f"from the IK solution stops at pose residual {residual[0]:.3g}")
        self._basis = _Task.of(J, self._rank).U[0]
        return self._finish(s, q, J, target)

    def _inverse_kinematics(self, target, nominal):
        kin = self._kinematics
        plant, world = kin.plant, kin.plant.world_frame()
        ik = InverseKinematics(plant, with_joint_limits=False)  # (the arm's own below: not the other arms')
        p_WO, R_WO = target.p[0], RotationMatrix(target.R[0])
        ik.AddPositionConstraint(kin.frame, kin.p_EO, world, p_WO - IK_TOLERANCE, p_WO + IK_TOLERANCE)
        ik.AddOrientationConstraint(world, R_WO, kin.frame, kin.X_EO.rotation(), IK_TOLERANCE)
        q_all = ik.q()
        guess = plant.GetPositions(plant.CreateDefaultContext())
        others = np.delete(np.arange(len(guess)), kin.positions)
        ik.prog().AddBoundingBoxConstraint(guess[others], guess[others], q_all[others])
        mine = q_all[kin.positions]
        ik.prog().AddBoundingBoxConstraint(kin.lower, kin.upper, mine)
        if nominal is not None:
            ik.prog().AddQuadraticErrorCost(np.eye(kin.n), nominal, mine)
        starts = np.concatenate([[_inside(kin.default if nominal is None else nominal, kin.lower, kin.upper)],
                                 kin.random_configurations(IK_RESTARTS, np.random.default_rng(1))])
        for start in starts:
            guess[kin.positions] = start
            result = Solve(ik.prog(), guess)
            if result.is_success():
                break
        q = result.GetSolution(mine)
        if not result.is_success():
            R, p, _ = kin.pose_and_jacobian(q[None])
            residual = np.linalg.norm(_pose_error(target, R, p))
            raise UnreachableError(
                f"{self.name} cannot reach the object's pose at s = 0: inverse kinematics "
                f"({result.get_solver_id().name()}) fails with {result.get_solution_result()}, "
                f"pose residual {residual:.3g}")
        return q

    def _correct(self, q, target):
        """Newton's method on the pose error from q (m, n) towards ``target`` (a PosePoint of m).

        Returns (q, J (m, 6, n) at q, residual (m,), converged (m,)): minimum-norm steps J^+ e until
        |e| <= POSE_TOLERANCE; a point that moves more than MAX_CORRECTION fails.
        """
        return _driven(self._correcting(q, target), self._kinematics)

    def _correcting(self, q, target):
        """:meth:`_correct` as steps (:func:`_driven`)."""
        q, start = q.copy(), q.copy()
        m = len(q)
        J, residual = np.empty((m, 6, self.num_positions)), np.full(m, np.inf)
        active = np.arange(m)
        for iteration in range(MAX_NEWTON_ITERATIONS + 1):
            R, p, J[active] = yield ("pose_and_jacobian", q[active])
            error = _pose_error(_take(target, active), R, p)
            residual[active] = np.linalg.norm(error, axis=1)
            moving = residual[active] > POSE_TOLERANCE
            active, error = active[moving], error[moving]
            if not active.size or iteration == MAX_NEWTON_ITERATIONS:
                break
            q[active] += _newton_steps(J[active], error, self._rank)
            drift = np.max(np.abs(q[active] - start[active]), axis=1)
            active = active[np.isfinite(drift) & (drift <= MAX_CORRECTION)]
            if not active.size:
                break
        return q, J, residual, residual <= POSE_TOLERANCE

    def _finish(self, s, q, J, target, singularities=True):
        """The _Points at s (m,) of the corrected q (m, n) with its derivatives, J (m, 6, n) the
        task Jacobians at q; their margins and signs (what the march's singularity checks read)
        are NaN unless ``singularities``.

        Where every J is square of full rank (n = r = 6) q' and q'' are LU solves, cheaper than
        the SVD, and there is no range to check: an invertible J's range is all motions (the
        check would compare V with itself up to rounding), and a singular one is only reached
        where the margin waives the check. A J singular to LU takes the SVD's route."""
        return _driven(self._finishing(s, q, J, target, singularities), self._kinematics)

    def _finishing(self, s, q, J, target, singularities=True):
        """:meth:`_finish` as steps (:func:`_driven`)."""
        factors = _square_factors(J, self._rank)
        if factors is not None:  # (q' and q'' from one factorization)
            dq = square_solves._solve(*factors, np.ascontiguousarray(target.V))
            ddq = square_solves._solve(*factors, np.ascontiguousarray(target.A - (yield ("bias", q, dq))))
            if not singularities:
                return _Points(s, q, dq, ddq, np.full(len(s), np.nan), np.full(len(s), np.nan))
            return _Points(s, q, dq, ddq, _Task.margins(J), self._signs(J))
        task = _Task.of(J, self._rank)
        self._check_range(task, target.V, s, "velocity V")
        dq = task.solve(target.V)
        rhs = target.A - (yield ("bias", q, dq))
        self._check_range(task, rhs, s, "acceleration A - Jdot q'")
        ddq = task.solve(rhs)
        if not self._redundant:
            return _Points(s, q, dq, ddq, task.margin(), self._signs(J))
        rate = yield ("jacobian_rate", q, dq)
        ddq += task.null_part(np.einsum("min,mi->mn", rate, task.solve_transposed(dq)))
        return _Points(s, q, dq, ddq, task.margin(), np.zeros(len(s)))

    def _signs(self, J):
        """The signs (m,) of det(U0^T J) for J (m, 6, n), n = r."""
        return np.sign(np.linalg.det(np.einsum("ir,min->mrn", self._basis, J)))

    def _check_range(self, task, y, s, what):
        """UnreachableError unless y (m, 6) is in J's range where J is not singular (near a
        singularity J's range is too ill-determined to tell; the singularity is reported)."""
        miss = task.out_of_range(y)
        bad = np.flatnonzero(~(miss <= RANGE_TOLERANCE) & (task.margin() >= SINGULARITY_THRESHOLD))
        if bad.size:
            raise UnreachableError(
                f"{self.name} cannot make the path's motion at s = {s[bad[0]]:.6g}: the object's {what} "
                f"is outside the range of its task Jacobian (|y - J J^+ y| / (1 + |y|) = {miss[bad[0]]:.3g})")

    def _rate(self, q, s):
        """The minimum-norm rates J^+(q) V(s), shape (m, n), for q (m, n) and s (m,)."""
        J = self._kinematics.pose_and_jacobian(q)[2]
        return _Task.of(J, self._rank).solve(self._path.evaluate_many(s).V)

    def _predict(self, start, s):
        """q at s (m,) predicted from the _Points ``start``: Taylor's q + q' h + q'' h^2 / 2, or
        for a redundant arm one RK4 step of q' = J^+ V (h = s - start.s)."""
        h = (s - start.s)[:, None]
        if not self._redundant:
            return start.q + h * start.dq + 0.5 * h ** 2 * start.ddq
        middle = start.s + 0.5 * h[:, 0]
        k2 = self._rate(start.q + 0.5 * h * start.dq, middle)
        k3 = self._rate(start.q + 0.5 * h * k2, middle)
        k4 = self._rate(start.q + h * k3, s)
        return start.q + h / 6.0 * (start.dq + 2.0 * k2 + 2.0 * k3 + k4)

    def _step(self, start, s):
        """Predict from ``start`` and correct at s (m,): (q, J, target, residual, converged)."""
        return _driven(self._stepping(start, s), self._kinematics)

    def _stepping(self, start, s):
        """:meth:`_step` as steps (:func:`_driven`)."""
        target = self._path.evaluate_many(s)
        q, J, residual, ok = yield from self._correcting(self._predict(start, s), target)
        return q, J, target, residual, ok

    def _follow(self, start, s_end):
        """The _Points at ``s_end`` continued from the single point ``start``, the step halved
        where the corrector fails (and doubled again after a success). Raises _Lost."""
        point, full = start, s_end - start.s[0]
        step = full
        while point.s[0] != s_end:
            s = np.array([s_end if abs(step) >= abs(s_end - point.s[0]) else point.s[0] + step])
            q, J, target, residual, ok = self._step(point, s)
            if ok[0]:
                point = self._finish(s, q, J, target)
                step = 2.0 * step if abs(2.0 * step) <= abs(full) else full
            else:
                step *= 0.5
                if abs(step) < MIN_STEP:
                    raise _Lost(point.s[0], residual[0], point.margin[0])
        return point

    def _march(self, start):
        """The samples from ``start`` (s = 0) over the uniform grid, and the _Lost where they
        stop (None if they reach s = 1)."""
        points = [start]
        for s in np.linspace(0.0, 1.0, self._num_samples)[1:]:
            try:
                points.append(self._follow(points[-1], s))
            except _Lost as lost:
                return _join(points), lost
        return _join(points), None

    def _points(self, s, singularities=True):
        """The _Points at s (m,), each from its nearest sample (raises _Lost); their margins and
        signs NaN unless ``singularities`` (or they needed more steps) where J is square."""
        return _driven(self._pointing(s, singularities), self._kinematics)

    def _pointing(self, s, singularities):
        """:meth:`_points` as steps (:func:`_driven`; the points that need more steps than one
        take them on their own)."""
        samples = self._samples
        nearest = np.clip(np.rint(s * (self._num_samples - 1)).astype(int), 0, len(samples.s) - 1)
        start = _take(samples, nearest)
        q, J, target, residual, ok = yield from self._stepping(start, s)
        parts = [(yield from self._finishing(s[ok], q[ok], J[ok], _take(target, ok), singularities))]
        parts += [self._follow(_take(start, [i]), s[i]) for i in np.flatnonzero(~ok)]
        order = np.concatenate([np.flatnonzero(ok), np.flatnonzero(~ok)])
        return _take(_join(parts), np.argsort(order))

    def _evaluate(self, s, singularities=True):
        return _driven(self._evaluating(s, singularities), self._kinematics)

    def _evaluating(self, s, singularities):
        """:meth:`_evaluate` as steps (:func:`_driven`)."""
        try:
            return (yield from self._pointing(s, singularities))
        except _Lost as lost:
            raise UnreachableError(self._lost_problem(lost)[1]) from None

    def _margin_or_zero(self, s):
        """sigma_r / sigma_1 at one s, 0 where the continuation cannot reach s."""
        try:
            return self._points(np.array([s])).margin[0]
        except _Lost:
            return 0.0

    def _lowest_margin(self, a, b):
        """(s, sigma_r / sigma_1) at the lowest margin in [a, b]: golden-section search to
        SEARCH_TOLERANCE, compared with the margins at a and b."""
        ends = [(self._margin_or_zero(a), a), (self._margin_or_zero(b), b)]
        shrink = 0.5 * (np.sqrt(5.0) - 1.0)
        c, d = b - shrink * (b - a), a + shrink * (b - a)
        f_c, f_d = self._margin_or_zero(c), self._margin_or_zero(d)
        while b - a > SEARCH_TOLERANCE:
            if f_c <= f_d:
                b, d, f_d = d, c, f_c
                c = b - shrink * (b - a)
                f_c = self._margin_or_zero(c)
            else:
                a, c, f_c = c, d, f_d
                d = a + shrink * (b - a)
                f_d = self._margin_or_zero(d)
        margin, s = min(ends + [(f_c, c), (f_d, d)])
        return s, margin

    def _singularity_problem(self):
        """(s, message) at the first singularity along the samples, or None."""
        samples = self._samples
        for a, b in _suspect_brackets(samples):
            s, margin = self._lowest_margin(samples.s[a], samples.s[b])
            if margin < SINGULARITY_THRESHOLD:
                return s, (f"{self.name} passes a singularity at s = {s:.6g}: the task Jacobian's "
                           f"sigma_r / sigma_1 falls to {margin:.3g} (threshold {SINGULARITY_THRESHOLD:g})")
        return None

    def _lost_problem(self, lost):
        if lost is None:
            return None
        return lost.s, (f"{self.name} cannot follow the path beyond s = {lost.s:.6g}: the corrector "
                        f"does not converge there (pose residual {lost.residual:.3g}, sigma_r / sigma_1 = "
                        f"{lost.margin:.3g}): the pose leaves the arm's reach or the arm turns singular")

    def _limit_problem(self):
        kin, samples = self._kinematics, self._samples
        outside = (samples.q < kin.lower - LIMIT_TOLERANCE) | (samples.q > kin.upper + LIMIT_TOLERANCE)
        if not outside.any():
            return None
        k, j = np.argwhere(outside)[0]
        return samples.s[k], (f"{self.name} leaves the limits [{kin.lower[j]:.6g}, {kin.upper[j]:.6g}] of "
                              f"{kin.names[j]} at s = {samples.s[k]:.6g} (q = {samples.q[k, j]:.6g})")


def _suspect_brackets(samples):
    """Sample index pairs (a, b), in order, that may hide a singularity: around each local
    minimum of the margin that is within 4 times its rise to a neighbour (a V-shaped dip reaching
    zero within 4 sample spacings), around each sample below the threshold, and each sign change
    of det(U0^T J)."""
    margin, last = samples.margin, len(samples.margin) - 1
    brackets = set()
    for i, value in enumerate(margin):
        near = margin[max(i - 1, 0):i + 2]
        dip = value == near.min() and value <= 4.0 * (near.max() - value)
        if dip or value < SINGULARITY_THRESHOLD:
            brackets.add((max(i - 1, 0), min(i + 1, last)))
    brackets.update((i, i + 1) for i in np.flatnonzero(samples.sign[:-1] * samples.sign[1:] < 0))
    return sorted(brackets)


def _inside(q, lower, upper):
    """q (n,) moved 1 % of the range inside its finite limits where it lies outside."""
    margin = np.where(np.isfinite(upper - lower), 0.01 * (upper - lower), 0.0)
    return np.clip(q, lower + margin, upper - margin)


def _check_kinematics(kinematics, n, name):
    """``kinematics`` (None, or generated for an arm of n joints), or the package's error."""
    if kinematics is None:
        return None
    function = getattr(kinematics, "function", None)
    if not (callable(getattr(kinematics, "pose_and_jacobian", None)) and callable(getattr(kinematics, "bias", None))
            and getattr(function, "num_joints", None) == n):
        raise CmmsError(f"{name}: kinematics must be SymbolicCoefficients.arm_kinematics of an arm of {n} joints, "
                        f"got {plain(kinematics)}")
    return kinematics


def _check_name(name):
    if not isinstance(name, str) or not name:
        raise CmmsError(f"the arm's name must be a non-empty string, got {plain(name)}")
    return name


def _check_plant(plant, instance, frame, name):
    """CmmsError unless ``frame`` is a Frame of ``instance`` in the finalized float ``plant``
    whose joints are all revolute, prismatic or welds, with at least one joint position."""
    if not isinstance(plant, MultibodyPlant) or not plant.is_finalized():
        raise CmmsError(f"{name}: plant must be a finalized float MultibodyPlant, got {plain(plant)}")
    if not isinstance(instance, ModelInstanceIndex) or not 0 <= int(instance) < plant.num_model_instances():
        raise CmmsError(f"{name}: instance must be a ModelInstanceIndex of the plant, got {plain(instance)}")
    if (not isinstance(frame, Frame) or frame.GetParentPlant() is not plant
            or frame.model_instance() != instance):
        raise CmmsError(f"{name}: end_effector_frame must be a Frame of model instance "
                        f"{plant.GetModelInstanceName(instance)!r} in the plant, got {plain(frame)}")
    joints = [plant.get_joint(index) for index in plant.GetJointIndices(instance)]
    others = [joint.name() for joint in joints if joint.type_name() not in _ALLOWED_JOINTS]
    if others:
        raise CmmsError(f"{name}: only revolute and prismatic joints are supported, not {others}")
    if plant.num_positions(instance) == 0:
        raise CmmsError(f"{name}: model instance {plant.GetModelInstanceName(instance)!r} has no joints")
