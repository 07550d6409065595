import math

import numpy as np
import pytest

from smm_gym.camera import Camera, point_interaction_matrix
from smm_gym.geometry import invert_pose, se3_exp


def test_from_fov_and_K():
    cam = Camera.from_fov(100, 80, 90.0)
    assert cam.fx == pytest.approx(50.0) and cam.fy == pytest.approx(50.0)
    np.testing.assert_allclose(cam.K, [[50, 0, 50], [0, 50, 40], [0, 0, 1]])
    u, v = cam.pixel_grid
    assert u.shape == (80, 100) and u[0, 99] == 99 and v[79, 0] == 79
    x, y = cam.normalized_grid
    assert x[0, 50] == 0 and y[40, 0] == 0 and x[0, 0] == pytest.approx(-1.0)


def test_interaction_matrix_matches_finite_differences_of_projection():
    """L_x predicts how projected points move when the camera moves with a twist."""
    rng = np.random.default_rng(3)
    points_world = np.column_stack([rng.uniform(-0.5, 0.5, (20, 2)), rng.uniform(0.5, 2, 20)])
    wTc = np.eye(4)

    def normalized(pose):
        p = (invert_pose(pose) @ np.c_[points_world, np.ones(20)].T)[:3]
        return np.stack([p[0] / p[2], p[1] / p[2]], -1)

    x = normalized(wTc)
    L = point_interaction_matrix(x[:, 0], x[:, 1], points_world[:, 2])
    assert L.shape == (20, 2, 6)
    h = 1e-6
    for k in range(6):
        twist = np.zeros(6)
        twist[k] = h
        fd = (normalized(wTc @ se3_exp(twist)) - normalized(wTc @ se3_exp(-twist))) / (2 * h)
        np.testing.assert_allclose(L[:, :, k], fd, rtol=1e-5, atol=1e-7)


def test_interaction_matrices_of_all_pixels():
    cam = Camera.from_fov(8, 6, 60.0)
    L = cam.interaction_matrices(2.0)
    assert L.shape == (6, 8, 2, 6)
    x, y = cam.normalized_grid
    np.testing.assert_allclose(L[2, 3], point_interaction_matrix(x[2, 3], y[2, 3], 2.0))


def test_spheres_outside_view_have_no_point_in_the_image():
    """Spheres flagged outside have no surface point projecting into the image (points
    sampled on each sphere, projected by hand); the flag is not vacuous either way."""
    cam = Camera(fx=80.0, fy=70.0, cx=49.5, cy=39.5, width=100, height=80)
    rng = np.random.default_rng(0)
    centres = rng.uniform((-2, -2, -1), (2, 2, 2), (400, 3))
    radii = rng.uniform(0.01, 0.5, 400)
    outside = cam.spheres_outside_view(centres, radii)
    assert 50 < outside.sum() < 350
    directions = rng.normal(size=(2000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    for c, r, out in zip(centres, radii, outside, strict=True):
        p = c + r * directions
        p = p[p[:, 2] > 1e-6]
        u = cam.fx * p[:, 0] / p[:, 2] + cam.cx
        v = cam.fy * p[:, 1] / p[:, 2] + cam.cy
        in_image = (u > -0.5) & (u < cam.width - 0.5) & (v > -0.5) & (v < cam.height - 0.5)
        if out:
            assert not in_image.any()
    # a sphere straddling a frustum edge and one just beyond it
    edge_x = (cam.width - 0.5 - cam.cx) / cam.fx  # x / z on the right edge
    assert not cam.spheres_outside_view([[edge_x + 0.05, 0.0, 1.0]], [0.1])[0]
    assert cam.spheres_outside_view([[edge_x + 0.3, 0.0, 1.0]], [0.1])[0]
    assert cam.spheres_outside_view([[0.0, 0.0, -0.5]], [0.2])[0]


def test_project_by_hand():
    cam = Camera(fx=100, fy=200, cx=50, cy=40, width=100, height=80)
    np.testing.assert_allclose(cam.project([[0.1, -0.2, 2.0]]), [[55.0, 20.0]])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"width": 0}, "width"),
        ({"height": -3}, "height"),
        ({"fx": 0.0}, "fx"),
        ({"fy": math.inf}, "fy"),
        ({"width": 10.5}, "width"),
    ],
)
def test_bad_intrinsics(kwargs, message):
    base = {"fx": 100.0, "fy": 100.0, "cx": 50.0, "cy": 50.0, "width": 100, "height": 100}
    with pytest.raises(ValueError, match=message):
        Camera(**{**base, **kwargs})


def test_bad_depth():
    with pytest.raises(ValueError, match="depth"):
        point_interaction_matrix(0.0, 0.0, 0.0)
