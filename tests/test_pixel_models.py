"""Pixel models against independent references: direct per-pixel evaluation of each model's
definition, brute-force integration of the texture over the true pixel square, and aliasing."""

import math

import numpy as np
import pytest

from smm_gym.camera import Camera
from smm_gym.geometry import make_pose, make_pose_euler
from smm_gym.pixel_models import PIXEL_MODELS, footprint_widths, pixel_integral
from smm_gym.rendering import PlaneRenderer, TexturedPlane
from smm_gym.textures import load_texture

CAMERA = Camera.from_fov(100, 100, 46.0)
FRONTAL = make_pose((0.1, 0.05, -2.0), (0.0, 0.0, 0.3))  # one footprint for every pixel
TILTED = make_pose_euler((0.1, 0.05, -2.4), (8.0, -6.0, 15.0))  # widths straddle 3 texels
EDGE = make_pose_euler((1.3, -1.2, -1.8), (5.0, 10.0, 30.0))  # the plane's corner in view
CLOSE = make_pose_euler((0.02, 0.01, -0.5), (4.0, -3.0, 10.0))  # magnified: < 1 texel/pixel


def checkerboard(size: int = 512) -> np.ndarray:
    """One-texel checkerboard: all of its energy at the texture's Nyquist frequency."""
    return np.where(np.add.outer(np.arange(size), np.arange(size)) % 2 == 0, 255, 0).astype(
        np.uint8
    )


def direct_bilinear(texture: np.ndarray, M: np.ndarray, u: float, v: float) -> float | None:
    """ViSP's point sample of pixel (u, v) by hand: None where the ray misses the rectangle."""
    x, y, w = M @ (u, v, 1.0)
    x, y = x / w, y / w
    th, tw = texture.shape
    if not (0 <= x <= tw - 1 and 0 <= y <= th - 1):
        return None
    i, j = min(int(y), th - 2), min(int(x), tw - 2)
    fy, fx = y - i, x - j
    t = texture.astype(np.float64)
    top = (1 - fx) * t[i, j] + fx * t[i, j + 1]
    bottom = (1 - fx) * t[i + 1, j] + fx * t[i + 1, j + 1]
    return (1 - fy) * top + fy * bottom


def direct_area(texture: np.ndarray, M: np.ndarray, u: float, v: float, bg: float) -> float:
    """The ``"area"`` model of pixel (u, v) by its definition: footprint widths from central
    differences of the homography, box means with fractional coverage centred on the four
    neighbouring texels, bilinear interpolation between them."""

    def to_texture(p):
        q = M @ (*p, 1.0)
        return q[:2] / q[2]

    h = 1e-4
    dx_du = (to_texture((u + h, v)) - to_texture((u - h, v))) / (2 * h)
    dx_dv = (to_texture((u, v + h)) - to_texture((u, v - h))) / (2 * h)
    wx = max(math.hypot(dx_du[0], dx_dv[0]), 1.0)
    wy = max(math.hypot(dx_du[1], dx_dv[1]), 1.0)
    th, tw = texture.shape

    def coverage(centre: int, width: float, n: int) -> np.ndarray:
        """Overlap of [centre - width/2, centre + width/2] with the unit cell of each index."""
        lo, hi = centre - width / 2, centre + width / 2
        k = np.arange(math.floor(lo) - 1, math.ceil(hi) + 2)
        overlap = np.clip(np.minimum(hi, k + 0.5) - np.maximum(lo, k - 0.5), 0.0, None)
        inside = (k >= 0) & (k < n)
        return k, overlap, inside

    def box_mean(i: int, j: int) -> float:
        ky, oy, iy = coverage(i, wy, th)
        kx, ox, ix = coverage(j, wx, tw)
        values = np.full((len(ky), len(kx)), bg)
        sub = np.ix_(iy, ix)
        values[sub] = texture[np.ix_(ky[iy], kx[ix])]
        return float(oy @ values @ ox) / (wx * wy)

    x, y = to_texture((u, v))
    j, i = math.floor(x), math.floor(y)
    fx, fy = x - j, y - i
    return (1 - fy) * ((1 - fx) * box_mean(i, j) + fx * box_mean(i, j + 1)) + fy * (
        (1 - fx) * box_mean(i + 1, j) + fx * box_mean(i + 1, j + 1)
    )


def test_unknown_pixel_model_names_the_accepted_ones():
    plane = TexturedPlane(np.zeros((8, 8), np.uint8), (1.0, 1.0))
    with pytest.raises(ValueError, match=r"'area', 'bilinear', 'mipmap'") as err:
        PlaneRenderer(plane, CAMERA, pixel_model="trilinear")
    assert "'trilinear'" in str(err.value)
    with pytest.raises(ValueError, match="pixel_model"):
        PlaneRenderer(plane, CAMERA, pixel_model=None)


@pytest.mark.parametrize(
    "pose", [FRONTAL, TILTED, EDGE, CLOSE], ids=["frontal", "tilted", "edge", "close"]
)
def test_bilinear_is_point_sampling_inside_the_rectangle(pose):
    texture = load_texture("smooth-noise")
    renderer = PlaneRenderer(TexturedPlane(texture, (3.2, 3.2)), CAMERA, 17.0, "bilinear")
    image = renderer.render(pose, np.float32)
    M = renderer.texture_from_image(pose)
    errors, background = [], 0
    for v in range(0, CAMERA.height, 3):
        for u in range(0, CAMERA.width, 3):
            expected = direct_bilinear(texture, M, u, v)
            if expected is None:
                background += 1
                assert image[v, u] == 17.0
            else:
                errors.append(abs(image[v, u] - expected))
    if pose is EDGE:
        assert background > 100  # the corner of the plane is in view
    # OpenCV interpolates at 1/32-pixel positions: the error is a fraction of the gradient
    assert np.mean(errors) < 0.05 and np.max(errors) < 0.5


@pytest.mark.parametrize("texture", ["smooth-noise", "brick", "camera"])
@pytest.mark.parametrize("pose", [FRONTAL, TILTED, EDGE], ids=["frontal", "tilted", "edge"])
def test_area_matches_its_definition_evaluated_directly(texture, pose):
    tex = load_texture(texture)
    renderer = PlaneRenderer(TexturedPlane(tex, (3.2, 3.2)), CAMERA, 40.0, "area")
    image = renderer.render(pose, np.float32)
    M = renderer.texture_from_image(pose)
    rng = np.random.default_rng(0)
    pixels = rng.integers(0, (CAMERA.width, CAMERA.height), (60, 2))
    errors = [abs(image[v, u] - direct_area(tex, M, u, v, 40.0)) for u, v in pixels]
    # float32 box sums interpolated at OpenCV's 1/32-texel positions
    assert np.max(errors) < (0.1 if texture == "smooth-noise" else 1.0)
    assert np.mean(errors) < (0.02 if texture == "smooth-noise" else 0.2)


@pytest.mark.parametrize("texture", ["camera", "brick", "astronaut", "gravel"])
def test_area_is_closest_to_the_light_a_pixel_collects(texture):
    """Against brute-force integration over each pixel's square, ``area`` is within a grey
    level on photographs; point sampling and the old mip-mapping are several times farther."""
    plane = TexturedPlane(load_texture(texture), (3.2, 3.2))
    for pose in (FRONTAL, TILTED):
        renderers = {m: PlaneRenderer(plane, CAMERA, pixel_model=m) for m in PIXEL_MODELS}
        M = renderers["area"].texture_from_image(pose)
        reference = pixel_integral(plane.texture, M, (CAMERA.width, CAMERA.height))[5:-5, 5:-5]
        error = {
            m: float(np.abs(r.render(pose, np.float32)[5:-5, 5:-5] - reference).mean())
            for m, r in renderers.items()
        }
        assert error["area"] < 0.8
        assert error["bilinear"] > 3 * error["area"] and error["mipmap"] > 3 * error["area"]


def test_area_is_bilinear_under_magnification():
    tex = load_texture("camera")
    plane = TexturedPlane(tex, (3.2, 3.2))
    area = PlaneRenderer(plane, CAMERA, pixel_model="area").render(CLOSE, np.float32)
    point = PlaneRenderer(plane, CAMERA, pixel_model="bilinear").render(CLOSE, np.float32)
    # tilted views read the texture at float32 points (3e-5 texel at 500 texels): 0.002 grey
    assert np.abs(area - point).max() < 5e-3


@pytest.mark.parametrize("factor", [2, 4, 8])
@pytest.mark.parametrize("roll_deg", [0.0, 30.0])
def test_even_minification_of_a_checkerboard_is_flat(factor, roll_deg):
    """k texels per pixel, any sub-texel phase and roll: ``area`` renders the mean grey, where
    point sampling aliases."""
    plane = TexturedPlane(checkerboard(), (1.0, 1.0))
    camera = Camera.from_fov(100, 100, 20.0)
    texel = 1.0 / 511  # m
    depth = factor * texel * camera.fx
    rng = np.random.default_rng(factor)
    for phase in rng.uniform(0.0, 1.0, (3, 2)):
        pose = make_pose((*(phase * texel), -depth), (0.0, 0.0, math.radians(roll_deg)))
        area = PlaneRenderer(plane, camera, pixel_model="area").render(pose, np.float32)
        centre = area[35:65, 35:65]  # 240 texels across at 8x
        assert abs(centre.mean() - 127.5) < 0.5 and centre.std() < 0.5
    point = PlaneRenderer(plane, camera, pixel_model="bilinear").render(pose, np.float32)
    centre = point[35:65, 35:65]  # aliased to a false grey level or to a false pattern
    assert abs(centre.mean() - 127.5) > 20 or centre.std() > 20


def test_tilted_plane_minified_differently_per_axis_is_not_aliased():
    """60 deg of tilt: about 2 texels per pixel across and 4 along the tilt at the centre."""
    plane = TexturedPlane(checkerboard(), (1.0, 1.0))
    camera = Camera.from_fov(100, 100, 20.0)
    tilt, depth = math.radians(60.0), 1.11
    pose = make_pose_euler((0.0, -depth * math.sin(tilt), -depth * math.cos(tilt)), (-60, 0, 0))
    area = PlaneRenderer(plane, camera, pixel_model="area")
    wx, wy = footprint_widths(area.texture_from_image(pose), 50.0, 50.0)
    assert wx == pytest.approx(2.0, abs=0.05) and wy == pytest.approx(4.0, abs=0.1)
    centre = area.render(pose, np.float32)[40:60, 40:60]
    assert abs(centre.mean() - 127.5) < 1 and centre.std() < 2
    point = PlaneRenderer(plane, camera, pixel_model="bilinear").render(pose, np.float32)
    assert point[40:60, 40:60].std() > 20


@pytest.mark.parametrize("model", PIXEL_MODELS)
def test_every_model_is_continuous_in_the_pose_and_keeps_flat_fields_flat(model):
    plane = TexturedPlane(load_texture("camera"), (3.2, 3.2))
    renderer = PlaneRenderer(plane, CAMERA, pixel_model=model)
    for pose in (FRONTAL, TILTED):
        nudged = pose @ make_pose((1e-5, 0.0, 1e-5))
        a, b = renderer.render(pose, np.float32), renderer.render(nudged, np.float32)
        assert np.abs(a - b).max() < 2.0
    flat = TexturedPlane(np.full((300, 300), 90, np.uint8), (10.0, 10.0))
    flat = PlaneRenderer(flat, CAMERA, pixel_model=model)
    assert np.abs(flat.render(TILTED, np.float32) - 90).max() < 1e-3


def test_area_colour_channels_are_filtered_alike():
    grey = load_texture("astronaut")
    colour = load_texture("astronaut", channels=3)
    plane_grey = PlaneRenderer(TexturedPlane(grey, (3.2, 3.2)), CAMERA)
    plane_rgb = PlaneRenderer(TexturedPlane(colour, (3.2, 3.2)), CAMERA)
    for pose in (FRONTAL, TILTED):
        rgb = plane_rgb.render(pose, np.float32)
        assert rgb.shape == (*CAMERA.shape, 3)
        direct = PlaneRenderer(
            TexturedPlane(np.ascontiguousarray(colour[..., 1]), (3.2, 3.2)), CAMERA
        ).render(pose, np.float32)
        np.testing.assert_allclose(rgb[..., 1], direct, atol=1e-3)
        assert plane_grey.render(pose).shape == CAMERA.shape


@pytest.mark.parametrize("model", PIXEL_MODELS)
def test_a_view_renders_the_same_whatever_was_rendered_before(model):
    """The renderer's caches (box sums, prefiltered textures) never change an image: a
    fronto-parallel view, then a tilted one, then the first again, equal a fresh render."""
    plane = TexturedPlane(load_texture("camera"), (3.2, 3.2))
    fresh = PlaneRenderer(plane, CAMERA, 0.0, model).render(FRONTAL, np.float32)
    reused = PlaneRenderer(plane, CAMERA, 0.0, model)
    for pose in (FRONTAL, FRONTAL, TILTED, make_pose((0.0, 0.0, -2.0), (0.0, 0.0, 0.0))):
        reused.render(pose, np.float32)
    np.testing.assert_array_equal(reused.render(FRONTAL, np.float32), fresh)
