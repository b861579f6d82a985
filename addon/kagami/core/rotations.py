# What the add-on needs beyond core/pose_math: Blender's Euler convention and the linear map of
# quaternion components under a fixed conjugation (how spline tracks move into bone space).
import math

import numpy as np

from .pose_math import euler_to_matrix, matrix_to_quat, quat_conj, quat_mul


def q_from_blender_euler(angles, order):
    """Blender's Euler rotation (radians; order "XYZ" applies X first, then Y, then Z, i.e.
    R = Rz Ry Rx) as a unit quaternion. That is pose_math's intrinsic order reversed."""
    reversed_order = order[::-1]
    degrees = [math.degrees(angles["XYZ".index(axis)]) for axis in reversed_order]
    return matrix_to_quat(euler_to_matrix(degrees, reversed_order))


def conjugation_matrix(b):
    """4x4 matrix C with C @ q == b * q * conj(b) for every quaternion q (linear in q)."""
    cols = [quat_mul(quat_mul(b, e), quat_conj(b)) for e in np.eye(4)]
    return np.array(cols).T


def left_multiplication_matrix(a):
    """4x4 matrix L with L @ q == a * q for every quaternion q."""
    return np.array([quat_mul(a, e) for e in np.eye(4)]).T
