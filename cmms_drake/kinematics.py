"""Joint paths q_i(s), q_i'(s), q_i''(s) of both arms from the object path (closed-form IK).

Each arm is a planar 3R chain in the paper's plane. Its tip (the end of link 3)
holds a grasp point of the object with link 3 at a fixed angle to the object,
so the tip's task (x, y, phi) follows the object path exactly; planar inverse
kinematics with the scenario's elbow sign gives q, and the task Jacobian gives
q' and q'' analytically (no finite differences).
"""

from typing import NamedTuple

import numpy as np

from cmms_drake.errors import UnreachableError

_TURN = np.array([[0.0, -1.0], [1.0, 0.0]])  # +90 deg rotation in the plane
#: |sin q2| below this is a stretched or folded elbow: the task Jacobian is singular.
SINGULAR_SIN_Q2 = 1e-6


def rotation(theta):
    """2x2 rotation matrix of angle ``theta`` (rad, counter-clockwise)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


class ArmGeometry(NamedTuple):
    """Planar geometry of one arm: base (x, y) in m, link lengths (3,) in m."""

    base: np.ndarray
    lengths: np.ndarray


class JointPathPoint(NamedTuple):
    """Joint path of both arms at one s: q, q', q'' each shape (2, 3) (rad, rad, rad)."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray


def grasp_task(point, offset, tip_angle):
    """The tip's task (x, y, phi) and its s-derivatives for a grasp at ``offset``.

    Args:
        point: the object's :class:`~cmms_drake.path.PathPoint`.
        offset: the grasp point in the object's frame, shape (2,), m.
        tip_angle: angle of link 3 relative to the object, rad.

    Returns:
        (x, dx, ddx), each shape (3,): position (m) and angle (rad) of the tip.
    """
    r = rotation(point.theta) @ offset
    g = point.p + r
    dg = point.dp + point.dtheta * (_TURN @ r)
    ddg = point.ddp + point.ddtheta * (_TURN @ r) - point.dtheta ** 2 * r
    return (np.append(g, tip_angle + point.theta), np.append(dg, point.dtheta),
            np.append(ddg, point.ddtheta))


def inverse_kinematics(geometry, elbow_sign, x, dx, ddx, s, arm):
    """Closed-form IK of a planar 3R arm with exact first and second derivatives.

    Args:
        geometry: the arm's :class:`ArmGeometry`.
        elbow_sign: +1 for q2 > 0, -1 for q2 < 0.
        x, dx, ddx: tip task (x, y, phi) and its s-derivatives, shape (3,).
        s, arm: where, for error messages (arm counted from 1).

    Returns:
        (q, dq, ddq), each shape (3,).

    Raises:
        UnreachableError: the tip pose is out of reach or at a singularity.
    """
    l1, l2, l3 = geometry.lengths
    phi = x[2]
    wrist = x[:2] - l3 * np.array([np.cos(phi), np.sin(phi)]) - geometry.base
    c2 = (wrist @ wrist - l1 ** 2 - l2 ** 2) / (2.0 * l1 * l2)
    if not abs(c2) <= 1.0:
        raise UnreachableError(
            f"arm {arm} cannot reach the grasp at s = {s:.6g}: its wrist at "
            f"{tuple(np.round(wrist + geometry.base, 6))} m is {np.linalg.norm(wrist):.6g} m from "
            f"the base, outside [{abs(l1 - l2):.6g}, {l1 + l2:.6g}] m")
    q2 = elbow_sign * np.arccos(c2)
    if abs(np.sin(q2)) < SINGULAR_SIN_Q2:
        raise UnreachableError(f"arm {arm} is singular at s = {s:.6g} (q2 = {q2:.6g} rad)")
    q1 = np.arctan2(wrist[1], wrist[0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    q = np.array([q1, q2, phi - q1 - q2])
    jacobian, drift = _task_jacobian(geometry.lengths, q)
    dq = np.linalg.solve(jacobian, dx)
    ddq = np.linalg.solve(jacobian, ddx - drift(dq))
    return q, dq, ddq


def _task_jacobian(lengths, q):
    """J (3x3) of the tip task and a function dq -> Jdot dq (3,)."""
    angles = np.cumsum(q)
    sin, cos = lengths * np.sin(angles), lengths * np.cos(angles)
    # Column j sums the links k >= j.
    jacobian = np.vstack([-np.cumsum(sin[::-1])[::-1], np.cumsum(cos[::-1])[::-1], np.ones(3)])

    def drift(dq):
        rates = np.cumsum(dq) ** 2
        return np.array([-cos @ rates, -sin @ rates, 0.0])

    return jacobian, drift


class JointPath:
    """q_i(s) of both arms that carry the object along ``path`` (paper Sec. 2.2).

    Args:
        path: an :class:`~cmms_drake.path.ObjectPath`.
        geometries: an :class:`ArmGeometry` per arm.
        grasp_offsets: grasp point of each arm in the object's frame, shape (2, 2), m.
        tip_angles: angle of link 3 of each arm relative to the object, rad.
        elbow_signs: +1/-1 per arm.
    """

    def __init__(self, path, geometries, grasp_offsets, tip_angles, elbow_signs):
        self.path = path
        self.geometries = tuple(geometries)
        self.grasp_offsets = np.asarray(grasp_offsets, dtype=float)
        self.tip_angles = tuple(float(a) for a in tip_angles)
        self.elbow_signs = tuple(elbow_signs)

    def evaluate(self, s):
        """The :class:`JointPathPoint` at ``s``; raises UnreachableError naming s and the arm."""
        point = self.path.evaluate(s)
        rows = []
        for arm, (geometry, offset, angle, sign) in enumerate(
                zip(self.geometries, self.grasp_offsets, self.tip_angles, self.elbow_signs)):
            task = grasp_task(point, offset, angle)
            rows.append(inverse_kinematics(geometry, sign, *task, s=float(s), arm=arm + 1))
        q, dq, ddq = (np.array(parts) for parts in zip(*rows))
        return JointPathPoint(q, dq, ddq)

    def check_reachable(self, num_samples=201):
        """Raise UnreachableError at the first unreachable s of a uniform sample (and both ends)."""
        for s in np.linspace(0.0, 1.0, num_samples):
            self.evaluate(s)

