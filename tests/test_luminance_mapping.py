"""DCT and PCA photometric subspaces: the bases against direct transforms, the learned PCA
against an SVD, its interaction matrix against finite differences, the per-scene cache,
convergence on several textures and a user image, bad input."""

import math

import numpy as np
import pytest
import scipy.fft

from smm_gym.camera import Camera
from smm_gym.controllers.features import pca as pca_module
from smm_gym.controllers.features.dct import DCTFeature, dct, dct_basis, zigzag_indices
from smm_gym.controllers.features.pca import PCAFeature, check_spanned, learn_pca, pca, view_offsets
from smm_gym.controllers.registry import make_controller
from smm_gym.evaluation.harness import make_env, reset_info, run_episode
from smm_gym.evaluation.scenarios import get_scenario
from smm_gym.geometry import make_pose, se3_exp, se3_log
from smm_gym.rendering import PlaneRenderer, TexturedPlane


def test_zigzag_matches_visp_order():
    """ViSP's own test (vpLuminanceDCT::vpMatrixZigZagIndex): a 3x3 matrix 0..8 read in
    zigzag is 0, 1, 3, 6, 4, 2, 5, 7, 8."""
    m = np.arange(9).reshape(3, 3)
    assert [m[r, c] for r, c in zigzag_indices(3, 3, 9)] == [0, 1, 3, 6, 4, 2, 5, 7, 8]
    assert zigzag_indices(4, 7, 6) == [(0, 0), (0, 1), (1, 0), (2, 0), (1, 1), (0, 2)]


def test_dct_basis_matches_scipy_dctn():
    """``B I`` equals the zigzag entries of scipy's orthonormal 2-D DCT-II; rows orthonormal;
    all components reconstruct the image."""
    rng = np.random.default_rng(0)
    image = rng.uniform(0, 255, (6, 9))
    basis = dct_basis(6, 9, 20)
    direct = scipy.fft.dctn(image, norm="ortho")
    expected = [direct[r, c] for r, c in zigzag_indices(6, 9, 20)]
    np.testing.assert_allclose(basis @ image.ravel(), expected, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(basis @ basis.T, np.eye(20), atol=1e-12)
    full = dct_basis(6, 9, 54)
    np.testing.assert_allclose(full.T @ (full @ image.ravel()), image.ravel(), atol=1e-9)


def test_dct_feature_low_frequencies_reconstruct_a_smooth_image(smooth_texture):
    """The first coefficient is the interior's mean times sqrt(n); the low frequencies keep most
    of a band-limited view, more of them keep more."""
    camera = Camera.from_fov(100, 100, 80.0)
    image = PlaneRenderer(TexturedPlane(smooth_texture, (3.2, 3.2)), camera).render(
        make_pose((0.0, 0.0, -1.0)), np.uint8
    )
    residuals = []
    for components in (64, 256):
        feature = DCTFeature(components)
        feature.setup(camera)
        s = feature.compute(image)
        pixels = feature.pixels(image)
        assert s[0] == pytest.approx(pixels.mean() * math.sqrt(pixels.size))
        residuals.append(np.std(feature.reconstruct(s).ravel() - pixels) / np.std(pixels))
    assert residuals[1] < residuals[0] < 0.5


def test_learn_pca_matches_svd():
    """The Gram-matrix PCA spans the leading right singular subspace of the centred data and
    reports its explained variance ratios."""
    rng = np.random.default_rng(1)
    data = rng.standard_normal((40, 6)) @ rng.standard_normal((6, 300)) + rng.normal(
        0, 0.01, (40, 300)
    )
    basis, mean, explained = learn_pca(data, 4)
    _, sv, vt = np.linalg.svd(data - data.mean(0), full_matrices=False)
    np.testing.assert_allclose(mean, data.mean(0))
    np.testing.assert_allclose(np.abs(basis @ vt[:4].T), np.eye(4), atol=1e-5)
    np.testing.assert_allclose(explained, sv[:4] ** 2 / np.sum(sv**2), rtol=1e-5)
    check_spanned(np.array([0.5, 0.1, 0.0]), 2)  # the cached directions a controller keeps
    with pytest.raises(ValueError, match="the views span fewer than 3 dimensions"):
        check_spanned(np.array([0.5, 0.1, 0.0]), 3)


def test_view_offsets_stay_in_the_sampled_range_and_on_the_env_axes():
    camera = Camera.from_fov(100, 100, 60.0)
    rng = np.random.default_rng(2)
    planar = view_offsets(camera, 2.0, ("vx", "vy", "wz"), 200, 0.25, 10.0, rng)
    twists = np.array([se3_log(o) for o in planar])
    np.testing.assert_allclose(twists[:, 2:5], 0.0, atol=1e-12)
    free = np.array([o[:3, 3] for o in view_offsets(camera, 2.0, TWIST6, 200, 0.25, 10.0, rng)])
    footprint = 2.0 * camera.width / camera.fx
    assert np.all(np.abs(free[:, 0]) <= 0.25 * footprint) and np.all(free[:, 2] <= 0)
    assert np.all(free[:, 2] >= -0.25 * 2.0 / 2) and np.ptp(free[:, 0]) > 0.3 * footprint


TWIST6 = ("vx", "vy", "vz", "wx", "wy", "wz")


def test_pca_interaction_matches_finite_differences(smooth_texture):
    """L = U_k^T L_I against central differences of the projected rendered views."""
    camera = Camera.from_fov(100, 100, 80.0)
    renderer = PlaneRenderer(TexturedPlane(smooth_texture, (3.2, 3.2)), camera)
    wTc = make_pose((0.0, 0.0, -1.0))
    feature = PCAFeature()
    feature.setup(camera)
    offsets = view_offsets(camera, 1.0, TWIST6, 300, 0.25, 10.0, np.random.default_rng(3))
    views = np.stack([feature.pixels(renderer.render(wTc @ o, np.float32)) for o in offsets])
    feature.set_basis(*learn_pca(views, 16)[:2])
    L = feature.interaction(renderer.render(wTc, np.float32), depth=1.0)
    steps = (
        np.array([1 / camera.fx, 1 / camera.fy, 5 / camera.fx, 1 / camera.fy, 1 / camera.fx, 0.02])
        * 0.5
    )
    for k, h in enumerate(steps):
        twist = np.zeros(6)
        twist[k] = h
        plus = feature.compute(renderer.render(wTc @ se3_exp(twist), np.float32))
        minus = feature.compute(renderer.render(wTc @ se3_exp(-twist), np.float32))
        fd = (plus - minus) / (2 * h)
        assert np.linalg.norm(L[:, k] - fd) / np.linalg.norm(fd) < 0.13, k


def test_pca_learns_once_per_scene(monkeypatch):
    """The basis is learned from the env's renderer at the first reset of a scene, reused for
    the next episode of the same scene (no rendering) and learned again for another one; the
    same seed gives the same basis."""
    monkeypatch.setattr(pca_module, "_CACHE", type(pca_module._CACHE)())
    env = make_env("Planar3DoF-v0", 5)
    spec = get_scenario("paper-table1").episodes()[0]
    calls = []

    def reset(policy, **env_kwargs):
        observation, info = env.reset(
            seed=0, options=spec.reset_options(env.unwrapped.default_desired_pose)
        )
        info = reset_info(env, info)
        render = info["render_view"]
        info["render_view"] = lambda pose: calls.append(1) or render(pose)
        policy.reset(observation, info)
        return policy.feature.basis.copy()

    first = reset(pca(samples=60, components=8))
    assert len(calls) == 1 + 60  # the probe view that keys the scene, then the 60 learned
    again = reset(pca(samples=60, components=8))
    assert len(calls) == 62  # the probe alone: the basis is the cached one
    np.testing.assert_array_equal(first, again)
    fewer = reset(pca(samples=60, components=4))  # another count: the same learned views
    assert len(calls) == 63 and np.array_equal(fewer, first[:4])
    env = make_env("Planar3DoF-v0", 5, texture="brick")
    other = reset(pca(samples=60, components=8))
    assert len(calls) == 63 + 61 and not np.allclose(other, first)


@pytest.mark.parametrize("texture", ["camera", "astronaut", "rocket", "user-file"])
@pytest.mark.parametrize("controller", ["dct", "pca"])
def test_dct_and_pca_converge_on_several_textures(controller, texture, tmp_path):
    """Precise (1 mm, 0.1 deg) from the first planar shells (0.05, 0.1 and 0.2 m, rolls of 2.5
    to 10 deg) on the default texture, two others of the suite and a photograph passed as a
    user image file (the paper's larger Table 1 starts per texture: docs/controllers.md)."""
    if texture == "user-file":
        import cv2
        from skimage import data

        texture = tmp_path / "coffee.png"
        cv2.imwrite(str(texture), data.coffee()[:, :, ::-1])
    env = make_env("Planar3DoF-v0", 300, texture=texture)
    for spec in get_scenario("shells").episodes()[:3]:
        result = run_episode(env, make_controller(controller), spec, scenario="shells")
        assert result.success, (
            texture,
            result.final_translation_error,
            result.final_rotation_error,
        )


def test_dct_visp_schedule_and_bad_input():
    assert dct(law="lm").law.mu_switch_iteration == 50
    with pytest.raises(ValueError, match="components must be a positive integer, got 0"):
        dct(components=0)
    with pytest.raises(ValueError, match="components must be in"):
        feature = DCTFeature(10**6)
        feature.setup(Camera.from_fov(40, 40, 60.0))
    with pytest.raises(ValueError, match="border must be an integer >= 3"):
        DCTFeature(border=2)
    with pytest.raises(ValueError, match="components \\(40\\) must be fewer than samples \\(30\\)"):
        pca(components=40, samples=30)
    with pytest.raises(ValueError, match="spread must be in \\(0, 1\\]"):
        pca(spread=0.0)
    with pytest.raises(ValueError, match="roll_deg must be in"):
        pca(roll_deg=-1.0)
    with pytest.raises(ValueError, match=r"samples must be an integer >= 2, got 1\.5"):
        pca(samples=1.5)
    with pytest.raises(RuntimeError, match="no basis yet"):
        feature = PCAFeature()
        feature.setup(Camera.from_fov(40, 40, 60.0))
        feature.compute(np.zeros((40, 40), np.uint8))


def test_pca_needs_the_scene_model_at_reset():
    env = make_env("Planar3DoF-v0", 5)
    observation, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="render_view"):
        pca(samples=40, components=4).reset(observation, info)


def test_visp_mapping_scenario_geometry():
    """ViSP's photometricMappingVisualServoing start: 0.2 m farther, theta-u (15, -5, 5) deg."""
    scenario = get_scenario("visp-mapping")
    (spec,) = scenario.episodes()
    options = spec.reset_options(np.eye(4))
    start, desired = options["start_pose"], options["desired_pose"]
    np.testing.assert_allclose(desired[:3, 3], (0.0, 0.0, -0.8))
    rotation = np.degrees(np.linalg.norm(se3_log(np.linalg.inv(desired) @ start)[3:]))
    assert rotation == pytest.approx(math.degrees(np.linalg.norm(np.radians((15, -5, 5)))))
    assert scenario.env_kwargs["desired_depth"] == 0.8
    assert scenario.env_kwargs["intrinsics"] == (870.0, 870.0, 160.0, 120.0)
