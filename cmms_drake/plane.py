"""The paper's vertical plane inside Drake's world: paper (x, y) is world (x, z).

A point (x, y) of the paper is the world point (x, 0, y), and an angle theta
(counter-clockwise in the paper's picture) is a rotation by -theta about world
y, which is a rotation by +theta about the plane's normal (0, -1, 0). Gravity
is Drake's default (0, 0, -9.81), the paper's (0, -9.81).
"""

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

#: The plane's normal (the paper's z axis, out of the page) as a world vector.
PLANE_NORMAL = np.array([0.0, -1.0, 0.0])
#: Paper's axes (x, y, z) as world vectors, rows: z is out of the paper's page.
PAPER_AXES_IN_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], PLANE_NORMAL])


def plane_to_world(xy, theta=0.0):
    """Pose in the world of a frame at paper-plane point ``xy`` (m) turned by ``theta`` (rad)."""
    return RigidTransform(RotationMatrix.MakeYRotation(-theta), [xy[0], 0.0, xy[1]])


def plane_vector_to_world(v):
    """A paper-plane vector (2,) as a world vector (3,); also (m, 2) -> (m, 3)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 0], np.zeros(v.shape[:-1]), v[..., 1]], axis=-1)


def world_to_plane(v):
    """World vectors (..., 3) as paper-plane vectors (..., 2): (x, z)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 0], v[..., 2]], axis=-1)
