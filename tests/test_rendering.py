"""The plane renderer against independent geometry: points projected by hand with the camera."""

import math

import cv2
import numpy as np
import pytest

from smm_gym.camera import Camera
from smm_gym.geometry import invert_pose, make_pose, make_pose_euler
from smm_gym.pixel_models import PIXEL_MODELS
from smm_gym.rendering import PlaneRenderer, TexturedPlane, ViewOverlap

CAMERA = Camera(fx=400.0, fy=420.0, cx=160.0, cy=120.0, width=320, height=240)
DOTS = [(150, 110), (250, 110), (200, 150), (150, 190), (250, 190), (180, 130)]  # texel (col, row)


def dot_plane() -> TexturedPlane:
    texture = np.zeros((301, 401), np.uint8)
    for c, r in DOTS:
        texture[r - 2 : r + 3, c - 2 : c + 3] = 255
    return TexturedPlane(texture, (0.8, 0.6))


POSES = [
    make_pose((0.0, 0.0, -1.0)),
    make_pose((0.05, -0.03, -1.1), (0.0, 0.0, math.radians(30))),
    make_pose_euler((0.05, 0.02, -1.1), (8.0, -10.0, 5.0)),
    make_pose_euler((-0.25, 0.0, -0.9), (0.0, 20.0, -40.0)),
]


def centroid(image: np.ndarray, near: np.ndarray, radius: int = 6) -> np.ndarray:
    u0, v0 = np.round(near).astype(int)
    patch = image[v0 - radius : v0 + radius + 1, u0 - radius : u0 + radius + 1].astype(np.float64)
    vv, uu = np.mgrid[v0 - radius : v0 + radius + 1, u0 - radius : u0 + radius + 1]
    return np.array([(uu * patch).sum(), (vv * patch).sum()]) / patch.sum()


@pytest.mark.parametrize("model", PIXEL_MODELS)
@pytest.mark.parametrize("pose", POSES)
def test_dots_land_where_the_camera_projects_them(pose, model):
    plane = dot_plane()
    image = PlaneRenderer(plane, CAMERA, pixel_model=model).render(pose, np.float32)
    world = plane.plane_points(DOTS)
    camera_points = (invert_pose(pose) @ np.c_[world, np.ones(len(world))].T)[:3].T
    expected = CAMERA.project(camera_points)
    for uv in expected:
        assert 8 < uv[0] < CAMERA.width - 8 and 8 < uv[1] < CAMERA.height - 8
        np.testing.assert_allclose(centroid(image, uv), uv, atol=0.15)


@pytest.mark.parametrize("model", PIXEL_MODELS)
@pytest.mark.parametrize("pose", POSES)
def test_plane_image_is_the_projected_rectangle(pose, model):
    plane = TexturedPlane(np.full((201, 301), 255, np.uint8), (0.3, 0.2))
    image = PlaneRenderer(plane, CAMERA, pixel_model=model).render(pose, np.float32) / 255.0
    corners = plane.plane_points([(0, 0), (300, 0), (300, 200), (0, 200)])
    pixels = CAMERA.project((invert_pose(pose) @ np.c_[corners, np.ones(4)].T)[:3].T)
    inside = np.zeros(CAMERA.shape, np.uint8)
    cv2.fillConvexPoly(inside, np.round(pixels * 16).astype(np.int32), 1, shift=4)
    assert np.all((pixels > 2) & (pixels < (CAMERA.width - 3, CAMERA.height - 3)))
    # the rendered coverage is the projected quadrilateral; its edge spreads by under a pixel
    area = abs(cv2.contourArea(pixels.astype(np.float32)))
    perimeter = cv2.arcLength(pixels.astype(np.float32), closed=True)
    assert abs(image.sum() - area) < 1.0 * perimeter
    assert np.all(image[cv2.erode(inside, np.ones((3, 3))) > 0] > 0.99)
    assert np.all(image[cv2.dilate(inside, np.ones((5, 5))) == 0] == 0.0)


def test_background_and_back_side():
    plane = TexturedPlane(np.full((10, 10), 200, np.uint8), (0.1, 0.1))
    renderer = PlaneRenderer(plane, CAMERA, background=17)
    image = renderer.render(make_pose((0.0, 0.0, -1.0)))
    assert image[0, 0] == 17 and image[120, 160] == 200
    behind = make_pose((0.0, 0.0, 1.0))  # on the back side, looking away
    assert np.all(renderer.render(behind) == 17)
    facing_back = make_pose((0.0, 0.0, 1.0), (math.pi, 0.0, 0.0))  # looking at the back face
    assert np.all(renderer.render(facing_back) == 17)
    # horizon in view: the upper part of the image sees the sky
    horizon = make_pose_euler((0.0, 0.0, -0.2), (80.0, 0.0, 0.0))
    plane = TexturedPlane(np.full((10, 10), 200, np.uint8), (100.0, 100.0))
    img = PlaneRenderer(plane, CAMERA, background=17).render(horizon)
    assert img[0, 160] == 17 and img[-1, 160] == 200


def test_colour_rendering_keeps_channels():
    texture = np.zeros((50, 50, 3), np.uint8)
    texture[..., 0], texture[..., 2] = 250, 30
    image = PlaneRenderer(TexturedPlane(texture, (1.0, 1.0)), CAMERA).render(
        make_pose((0.0, 0.0, -1.0))
    )
    assert image.shape == (240, 320, 3) and tuple(image[120, 160]) == (250, 0, 30)


def test_view_overlap():
    plane = TexturedPlane(np.zeros((512, 512), np.uint8), (4.0, 4.0))
    wTd = make_pose((0.0, 0.0, -1.0))
    overlap = ViewOverlap(plane, CAMERA, wTd, grid=64)
    assert overlap(wTd) == 1.0
    half_width = 0.5 * CAMERA.width / CAMERA.fx  # half the footprint at 1 m
    assert overlap(wTd @ make_pose((half_width, 0.0, 0.0))) == pytest.approx(0.5, abs=0.02)
    assert overlap(wTd @ make_pose((0.0, 0.0, -1.0))) == 1.0  # twice as far sees it all
    assert overlap(wTd @ make_pose((0.0, 0.0, 0.0), (math.pi, 0.0, 0.0))) == 0.0
    with pytest.raises(ValueError, match="does not see"):
        ViewOverlap(plane, CAMERA, make_pose((0.0, 0.0, 1.0)))
