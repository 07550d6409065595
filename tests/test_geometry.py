import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from smm_gym.geometry import (
    check_pose,
    invert_pose,
    look_at,
    make_pose,
    make_pose_euler,
    pose_error,
    se3_exp,
    se3_log,
    skew,
    so3_exp,
    so3_log,
)

RNG = np.random.default_rng(42)


def random_rotvecs(n: int, max_angle: float = math.pi) -> np.ndarray:
    axes = RNG.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return axes * RNG.uniform(0, max_angle, (n, 1))


@pytest.mark.parametrize(
    "rotvec",
    [*random_rotvecs(20), (0, 0, 0), (1e-9, 0, 0), (math.pi - 1e-6, 0, 0), (0, 0.5 * math.pi, 0)],
)
def test_so3_matches_scipy(rotvec):
    R = so3_exp(rotvec)
    np.testing.assert_allclose(R, Rotation.from_rotvec(rotvec).as_matrix(), atol=1e-12)
    expected = Rotation.from_matrix(R).as_rotvec()
    np.testing.assert_allclose(so3_log(R), expected, atol=1e-6)


def test_tiny_rotations_are_not_rounded_away():
    np.testing.assert_allclose(
        so3_log(so3_exp((1e-8, -2e-9, 0.0))), (1e-8, -2e-9, 0.0), rtol=1e-6, atol=1e-15
    )


def test_skew_is_cross_product():
    w, p = RNG.normal(size=3), RNG.normal(size=3)
    np.testing.assert_allclose(skew(w) @ p, np.cross(w, p))


@pytest.mark.parametrize(
    "twist",
    [
        *np.c_[RNG.normal(size=(10, 3)), random_rotvecs(10, 3.0)],
        np.r_[0.3, -0.2, 0.1, 1e-7, 0, 0],
        np.zeros(6),
    ],
)
def test_se3_log_inverts_exp(twist):
    np.testing.assert_allclose(se3_log(se3_exp(twist)), twist, atol=1e-9)


def test_se3_exp_matches_integrated_motion():
    """A constant body twist integrated in many tiny steps reaches se3_exp(twist)."""
    twist = np.array([0.2, -0.1, 0.3, 0.4, -0.2, 0.6])
    T = np.eye(4)
    n = 20000
    for _ in range(n):
        step = np.eye(4)
        step[:3, :3] = np.eye(3) + skew(twist[3:] / n)
        step[:3, 3] = twist[:3] / n
        T = T @ step
    np.testing.assert_allclose(T, se3_exp(twist), atol=1e-4)


def test_euler_is_rx_ry_rz_product():
    a, b, c = 10.0, -20.0, 30.0
    rx = Rotation.from_euler("x", a, degrees=True).as_matrix()
    ry = Rotation.from_euler("y", b, degrees=True).as_matrix()
    rz = Rotation.from_euler("z", c, degrees=True).as_matrix()
    np.testing.assert_allclose(make_pose_euler((0, 0, 0), (a, b, c))[:3, :3], rx @ ry @ rz)


def test_pose_error_by_hand():
    desired = make_pose((0.0, 0.0, -1.0))
    # camera 0.1 m to the right and turned 10 deg about its optical axis
    current = desired @ make_pose((0.1, 0.0, 0.0), (0.0, 0.0, math.radians(10)))
    np.testing.assert_allclose(
        pose_error(current, desired), [0.1, 0.0, 0.0, 0.0, 0.0, math.radians(10)], atol=1e-12
    )
    # a rotated desired frame: the error is expressed in it
    desired = make_pose((1.0, 2.0, 3.0), (0.0, 0.0, math.pi / 2))
    current = make_pose((1.0, 2.5, 3.0), (0.0, 0.0, math.pi / 2))
    np.testing.assert_allclose(pose_error(current, desired)[:3], [0.5, 0.0, 0.0], atol=1e-12)


def test_invert_pose():
    T = make_pose(RNG.normal(size=3), random_rotvecs(1)[0])
    np.testing.assert_allclose(invert_pose(T) @ T, np.eye(4), atol=1e-12)


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.eye(3), "4x4"),
        (np.full((4, 4), np.nan), "finite"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "orthonormal"),
        (np.diag([-1.0, 1.0, 1.0, 1.0]), "orthonormal"),
    ],
)
def test_check_pose_rejects(bad, message):
    with pytest.raises(ValueError, match=message):
        check_pose(bad, "start_pose")


@pytest.mark.parametrize("angle", [9e-5, 3e-5])
def test_small_angle_series_match_the_matrix_exponential(angle):
    """Below 1e-4 rad the closed forms give way to Taylor series: they must agree with an
    independent reference (scipy's expm and rotvec) to rounding, not to the series' order."""
    from scipy.linalg import expm

    axis = np.array([0.6, -0.48, 0.64])  # unit
    w = angle * axis
    np.testing.assert_allclose(so3_log(so3_exp(w)), w, rtol=1e-13)
    R = Rotation.from_rotvec(w).as_matrix()
    np.testing.assert_allclose(so3_log(R), Rotation.from_matrix(R).as_rotvec(), rtol=1e-13)
    twist = np.r_[300.0, -200.0, 1000.0, w]  # a long translation makes a's and b's terms show
    generator = np.zeros((4, 4))
    generator[:3, :3], generator[:3, 3] = skew(w), twist[:3]
    np.testing.assert_allclose(se3_exp(twist), expm(generator), rtol=0, atol=1e-11)
    np.testing.assert_allclose(se3_log(expm(generator)), twist, rtol=1e-12)


def test_default_pose_and_look_at_by_hand():
    np.testing.assert_array_equal(make_pose(), np.eye(4))
    # 2 m behind the origin looking at it: the camera frame is the world frame
    np.testing.assert_allclose(look_at(np.array([0.0, 0.0, -2.0])), make_pose((0, 0, -2)))
    # from above and behind, 45 deg down: x stays world +x, y = z cross x
    pose = look_at(np.array([0.0, -3.0, -3.0]))
    h = math.sqrt(0.5)
    np.testing.assert_allclose(pose[:3, :3], [[1, 0, 0], [0, h, h], [0, -h, h]], atol=1e-12)
    np.testing.assert_array_equal(pose[:3, 3], [0.0, -3.0, -3.0])
    for position in ([0.0, -3.0, 0.0], [0.0, 0.0, 0.0]):  # along world y, or no axis at all
        with pytest.raises(ValueError, match="along world y"):
            look_at(np.array(position))


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.diag([1.0, 1.0, -1.0, 1.0]), "det \\+1"),  # a reflection
        (make_pose((0.1, 0, 0)) + np.diag([0, 0, 0, 1.0]), "last row"),
        (np.r_[np.eye(4)[:3], [[0.0, 0.0, 1.0, 1.0]]], "last row"),
        (np.eye(4) + np.diag([2e-5, 0, 0, 0]), "orthonormal"),
    ],
)
def test_check_pose_rejects_reflections_bad_rows_and_drift(bad, message):
    with pytest.raises(ValueError, match=message):
        check_pose(bad)


@pytest.mark.parametrize("scale", [1 + 1e-8, 1 - 1e-8])
def test_check_pose_accepts_rounding(scale):
    """Rounding far below the tolerance passes either way (a determinant just below 1 too)."""
    T = make_pose((1.0, 2.0, 3.0), (0.3, -0.2, 0.1))
    T[:3, :3] *= scale
    np.testing.assert_array_equal(check_pose(T), T)


@pytest.mark.parametrize("shape", [(5, 5), (4, 5), (3, 4)])
def test_check_pose_names_a_wrong_shape(shape):
    with pytest.raises(ValueError, match="4x4"):
        check_pose(np.eye(*shape))
