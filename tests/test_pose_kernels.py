"""The env step's batched pose arithmetic against ``smm_gym.geometry`` (scipy and OpenCV based)
and against projection by hand; a batch equals its rows computed one at a time, bit for bit."""

import numpy as np
import pytest

from smm_gym import pose_kernels
from smm_gym.camera import Camera
from smm_gym.geometry import make_pose, make_pose_euler, pose_error, se3_exp
from smm_gym.rendering import PointsInView

RNG = np.random.default_rng(5)
N = 500
POSES = np.stack(
    [make_pose_euler(RNG.uniform(-1, 1, 3), RNG.uniform(-180, 180, 3)) for _ in range(N)]
)
#: twists from 1e-7 (Taylor branch) to 3 rad (beyond a quarter turn)
TWISTS = RNG.normal(size=(N, 6)) * RNG.choice([1e-7, 1e-3, 0.1, 1.0, 3.0], size=(N, 1))


def test_integrate_is_the_pose_times_the_se3_exponential():
    out = np.empty_like(POSES)
    pose_kernels.integrate(POSES, TWISTS, out)
    expected = np.stack([p @ se3_exp(t) for p, t in zip(POSES, TWISTS, strict=True)])
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-13)


def test_pose_errors_match_geometry_including_rotations_near_pi():
    desired = np.stack(
        [make_pose_euler(RNG.uniform(-1, 1, 3), RNG.uniform(-180, 180, 3)) for _ in range(N)]
    )
    axes = RNG.normal(size=(100, 3))
    angles = np.pi - 10.0 ** RNG.uniform(-8, -2, 100)
    turns = [
        make_pose((0, 0, 0), a / np.linalg.norm(a) * t) for a, t in zip(axes, angles, strict=True)
    ]
    desired[:100] = POSES[:100] @ np.stack(turns)
    out = np.empty((N, 8))
    pose_kernels.pose_errors(POSES, desired, out)
    expected = np.stack([pose_error(p, d) for p, d in zip(POSES, desired, strict=True)])
    np.testing.assert_allclose(out[:, :6], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[:, 6], np.linalg.norm(expected[:, :3], axis=1), atol=1e-14)
    np.testing.assert_allclose(
        out[:, 7], np.degrees(np.linalg.norm(expected[:, 3:], axis=1)), atol=1e-10
    )


def test_visible_counts_match_projection_by_hand():
    camera = Camera.from_fov(100, 80, 46.0)
    points = RNG.uniform(-2, 2, (300, 3))
    view = PointsInView(points, camera)
    for pose in POSES[:50]:
        X = (points - pose[:3, 3]) @ pose[:3, :3]  # camera frame
        ahead = X[:, 2] > 0
        uv = camera.project(X[ahead])
        inside = (uv[:, 0] >= -0.5) & (uv[:, 0] <= 99.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= 79.5)
        assert view(pose) == pytest.approx(np.count_nonzero(inside) / len(points))


def test_a_batch_equals_its_rows_one_at_a_time():
    batch, single = np.empty_like(POSES), np.empty((1, 4, 4))
    pose_kernels.integrate(POSES, TWISTS, batch)
    errors, one = np.empty((N, 8)), np.empty((1, 8))
    pose_kernels.pose_errors(POSES, batch, errors)
    for n in range(N):
        pose_kernels.integrate(POSES[n : n + 1], TWISTS[n : n + 1], single)
        np.testing.assert_array_equal(single[0], batch[n])
        pose_kernels.pose_errors(POSES[n : n + 1], batch[n : n + 1], one)
        np.testing.assert_array_equal(one[0], errors[n])
