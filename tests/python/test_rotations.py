# Quaternion maths of the contracts (core.pose_math) and Blender's Euler convention and the
# linear quaternion maps (core.rotations), checked against independent constructions.
import math

import numpy as np
import pytest

from kagami.core import pose_math as pm
from kagami.core import rotations


def random_quats(n, seed=0):
    rng = np.random.default_rng(seed)
    return [pm.quat_normalize(q) for q in rng.normal(size=(n, 4))]


def test_hamilton_product_composes_rotations_right_to_left():
    a, b = random_quats(2, seed=1)
    v = np.array([0.3, -1.2, 0.7])
    assert np.allclose(pm.quat_rotate(pm.quat_mul(a, b), v), pm.quat_rotate(a, pm.quat_rotate(b, v)))
    assert np.allclose(pm.quat_to_matrix(pm.quat_mul(a, b)), pm.quat_to_matrix(a) @ pm.quat_to_matrix(b))


def test_matrix_to_quat_inverts_quat_to_matrix_with_w_not_negative():
    for q in random_quats(50, seed=2):
        back = pm.matrix_to_quat(pm.quat_to_matrix(q))
        assert back[0] >= 0
        assert np.allclose(back, q if q[0] >= 0 else -q, atol=1e-12)


def test_matrix_to_quat_rejects_a_reflection():
    with pytest.raises(ValueError, match="reflection"):
        pm.matrix_to_quat(np.diag([1.0, 1.0, -1.0]))


def test_zero_quaternion_is_an_error_not_a_nan():
    with pytest.raises(ValueError, match="no direction"):
        pm.quat_normalize([0, 0, 0, 0])


def test_axis_angle_round_trip_and_angle_between():
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    q = pm.quat_from_axis_angle(axis, 1.1)
    back_axis, back_angle = pm.quat_to_axis_angle(q)
    assert np.allclose(back_axis, axis) and math.isclose(back_angle, 1.1)
    assert math.isclose(pm.quat_angle_between(q, -q), 0.0, abs_tol=1e-7)  # same rotation
    assert math.isclose(pm.quat_angle_between(pm.IDENTITY_QUAT, q), 1.1)


def test_slerp_goes_the_short_way_at_constant_speed():
    a = pm.quat_from_axis_angle([0, 0, 1], 0.2)
    b = -pm.quat_from_axis_angle([0, 0, 1], 1.0)  # the same rotation as +, on the far hemisphere
    for t in (0.0, 0.25, 0.5, 1.0):
        assert math.isclose(pm.quat_angle_between(a, pm.quat_slerp(a, b, t)), 0.8 * t, abs_tol=1e-9)


def test_blender_euler_applies_the_first_axis_first():
    angles = (0.3, -0.5, 1.2)
    rx, ry, rz = (pm.quat_from_axis_angle(ax, a) for ax, a in zip(np.eye(3), angles))
    # "XYZ": X first, then Y, then Z, so R = Rz Ry Rx.
    expected = pm.quat_mul(rz, pm.quat_mul(ry, rx))
    got = rotations.q_from_blender_euler(angles, "XYZ")
    assert pm.quat_angle_between(got, expected) < 1e-9
    expected_zyx = pm.quat_mul(rx, pm.quat_mul(ry, rz))
    assert pm.quat_angle_between(rotations.q_from_blender_euler(angles, "ZYX"), expected_zyx) < 1e-9


def test_conjugation_and_left_multiplication_are_the_linear_maps():
    a, b, q = random_quats(3, seed=3)
    assert np.allclose(rotations.conjugation_matrix(b) @ q, pm.quat_mul(pm.quat_mul(b, q), pm.quat_conj(b)))
    assert np.allclose(rotations.left_multiplication_matrix(a) @ q, pm.quat_mul(a, q))
    # Conjugation by a unit quaternion keeps lengths: the matrix is orthogonal.
    c = rotations.conjugation_matrix(b)
    assert np.allclose(c @ c.T, np.eye(4))
