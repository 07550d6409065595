"""Photometric and PBVS controllers: interaction matrix against finite differences, convergence,
bad input."""

import math

import numpy as np
import pytest

from smm_gym.camera import Camera
from smm_gym.controllers.features.base import DERIVATIVE_KERNEL
from smm_gym.controllers.features.dct import DCTFeature
from smm_gym.controllers.features.pgm import PGMFeature
from smm_gym.controllers.features.photometric import PhotometricFeature, photometric
from smm_gym.controllers.features.smm import SMMFeature
from smm_gym.controllers.registry import CONTROLLERS, make_controller
from smm_gym.evaluation.harness import make_env, run_episode
from smm_gym.evaluation.scenarios import get_scenario
from smm_gym.geometry import make_pose, se3_exp
from smm_gym.rendering import PlaneRenderer, TexturedPlane
from smm_gym.textures import load_texture


def test_derivative_kernel_is_exact_on_ramps():
    ramp = np.tile(np.arange(20, dtype=np.float32) * 3.0, (5, 1))
    import cv2

    du = cv2.filter2D(ramp, cv2.CV_32F, DERIVATIVE_KERNEL[None, :])
    np.testing.assert_allclose(du[:, 5:-5], 3.0, rtol=1e-6)


FD_CASES = {
    # name: (feature factory, camera, rendered dtype, motion in px, tolerance or per-column ones)
    "photometric-100": (PhotometricFeature, Camera.from_fov(100, 100, 80.0), np.float32, 0.5, 0.12),
    "photometric-visp": (
        PhotometricFeature,
        Camera(870.0, 870.0, 160.0, 120.0, 320, 240),
        np.float32,
        0.5,
        (0.12, 0.12, 0.13, 0.12, 0.12, 0.12),  # vz: the footprint's blur, see the docstring
    ),
    "pgm-lambda1": (
        lambda: PGMFeature(1.0),
        Camera.from_fov(100, 100, 80.0),
        np.float32,
        0.5,
        0.12,
    ),
    "pgm-lambda4": (
        lambda: PGMFeature(4.0),
        Camera.from_fov(100, 100, 80.0),
        np.float32,
        0.5,
        (0.05, 0.05, 0.2, 0.07, 0.07, 0.05),  # vz: the divergence term, see the docstring
    ),
    "smm": (SMMFeature, Camera.from_fov(100, 100, 80.0), np.uint8, 1.0, 0.25),
    "dct-32": (DCTFeature, Camera.from_fov(100, 100, 80.0), np.float32, 0.5, 0.12),
    "dct-64-visp": (
        lambda: DCTFeature(64),
        Camera(870.0, 870.0, 160.0, 120.0, 320, 240),
        np.float32,
        0.5,
        (0.12, 0.12, 0.13, 0.12, 0.12, 0.12),
    ),
}


@pytest.mark.parametrize("case", FD_CASES)
def test_interaction_matrices_match_finite_differences(case, smooth_texture):
    """Each column of L matches central differences of the features of rendered images for a
    camera motion along that axis (``motion`` px at the image edge), relative error (norm over
    pixels) below the case's tolerance. The texture is band-limited: on textures with pixel-scale
    detail the 7-tap filter's smoothed gradient departs from the true image derivative by up to
    ~50 %, which is inherent to photometric VS. SMM takes 8-bit images (its components depend on
    the grey level), whose quantization widens the finite differences' error to ~20 %. PGM's
    ``-grad G^T L_x`` ignores the divergence of the image motion, which a lambda-wide Gaussian
    turns into an error growing with lambda^2 (17 % on the vz column at lambda = 4 px).
    Images use the default ``"area"`` pixels, whose footprint (1.37 texels along y in the ViSP
    scene) changes with depth, and with it the blur: a term no interaction matrix models, hence
    13 % on that scene's vz column.
    """
    factory, camera, dtype, motion, tolerance = FD_CASES[case]
    tolerances = np.broadcast_to(tolerance, 6)
    size = (3.2, 3.2) if camera.width == 100 else (0.6, 0.43)
    renderer = PlaneRenderer(TexturedPlane(smooth_texture, size), camera)
    wTc = make_pose((0.0, 0.0, -1.0))
    feature = factory()
    feature.setup(camera)
    L = feature.interaction(renderer.render(wTc, dtype), depth=1.0)
    half = max(camera.width, camera.height) / 2
    steps = (
        np.array(
            [1 / camera.fx, 1 / camera.fy, 5 / camera.fx, 1 / camera.fy, 1 / camera.fx, 1 / half]
        )
        * motion
    )
    for k, h in enumerate(steps):
        twist = np.zeros(6)
        twist[k] = h
        plus = feature.compute(renderer.render(wTc @ se3_exp(twist), dtype))
        minus = feature.compute(renderer.render(wTc @ se3_exp(-twist), dtype))
        fd = (plus - minus) / (2 * h)
        error = np.linalg.norm(L[:, k] - fd) / np.linalg.norm(fd)
        assert error < tolerances[k], (k, error)


def run(env_id, controller, scenario, max_steps=600, **env_kwargs):
    s = get_scenario(scenario)
    env = make_env(env_id, max_steps, **{**s.env_kwargs, **env_kwargs})
    return [
        run_episode(env, make_controller(controller), spec, scenario=scenario)
        for spec in s.episodes()
    ]


def test_photometric_converges_on_the_visp_scenario():
    (result,) = run("FreeCamera6DoF-v0", "photometric", "visp")
    assert result.initial_translation_error == pytest.approx(0.3604, abs=1e-4)
    assert result.initial_rotation_error == pytest.approx(25.5, abs=0.05)
    assert result.success and result.stop_reason == "converged"
    assert result.final_translation_error < 1e-3 and result.final_rotation_error < 0.1


@pytest.mark.parametrize("controller", ["photometric", "smm", "pgm", "ibvs"])
def test_converges_on_paper_table1(controller):
    results = run("Planar3DoF-v0", controller, "paper-table1")
    assert len(results) == 5
    for r in results:
        assert r.success, r
        assert r.final_translation_error < 1e-3 and r.final_rotation_error < 0.1


@pytest.mark.parametrize(
    "controller, kwargs, stops",
    [
        ("photometric", {"gain": 20.0}, True),
        ("smm", {}, True),
        ("pgm", {}, False),
        ("ibvs", {}, True),
    ],
)
def test_converges_on_paper_table2_starts_3_and_4(controller, kwargs, stops):
    """Photometric at a gain of 20/s: ViSP's 30/s is past its stability limit on these images
    (see test_photometric_loop_gain_at_the_desired_pose). ``pgm`` ends within the tolerance
    with its twist about the stop rule's thresholds: whether it trips the rule before the time
    limit is decided at rounding (57 of its episodes switched between the two when the env's
    arithmetic changed, CHANGELOG.md), so only its precision is checked."""
    scenario = get_scenario("paper-table2")
    env = make_env("FreeCamera6DoF-v0", 800)
    for spec in scenario.episodes()[2:4]:
        r = run_episode(env, make_controller(controller, **kwargs), spec)
        assert r.success and (r.stop_reason == "converged" or not stops), r
        assert r.final_translation_error < 1e-3 and r.final_rotation_error < 0.1


@pytest.mark.parametrize("model, stable_at_visp_gain", [("area", False), ("mipmap", True)])
def test_photometric_loop_gain_at_the_desired_pose(model, stable_at_visp_gain):
    """Near the goal the LM servo maps a pose error d to ``(1 - g dt A) d`` with
    ``A = (L^T L + mu D)^-1 L^T J``, ``L`` the 7-tap-gradient interaction matrix and ``J`` the
    images' true Jacobian (central differences): stable when ``g dt max eig(A) < 2``. On the
    default scene's sharp ``area`` images the filter underestimates the derivative and ViSP's
    gain (30/s, dt 0.04 s) is past the limit; on the blurred ``mipmap`` images it was not."""
    camera = Camera.from_fov(100, 100, 46.0)
    plane = TexturedPlane(load_texture("camera"), (3.2, 3.2))
    renderer = PlaneRenderer(plane, camera, pixel_model=model)
    wTc = make_pose((0.0, 0.0, -2.0))
    feature = PhotometricFeature()
    feature.setup(camera)
    L = feature.interaction(renderer.render(wTc, np.float32), depth=2.0)
    J = np.empty_like(L)
    for k in range(6):
        twist = np.zeros(6)
        twist[k] = 2e-3 if k < 3 else 1e-3
        plus = feature.compute(renderer.render(wTc @ se3_exp(twist), np.float32))
        minus = feature.compute(renderer.render(wTc @ se3_exp(-twist), np.float32))
        J[:, k] = (plus - minus) / (2 * twist[k])
    H = L.T @ L
    A = np.linalg.solve(H + 1e-4 * np.diag(np.diag(H)), L.T @ J)
    loop_gain = 30.0 * 0.04 * np.linalg.eigvals(A).real.max()
    assert (loop_gain < 2.0) == stable_at_visp_gain, loop_gain
    assert 20.0 * 0.04 * np.linalg.eigvals(A).real.max() < 2.0  # the gain the test above uses


def test_pgm_schedule_is_coarse_to_fine_and_restarts():
    env = make_env("FreeCamera6DoF-v0", 400)
    policy = make_controller("pgm")
    (spec,) = get_scenario("paper-table2").episodes(count=3)[2:]
    obs, info = env.reset(
        seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
    )
    policy.reset(obs, info)
    scales = []
    for _ in range(400):
        obs, *_, info = env.step(policy.act(obs, info))
        scales.append(policy.diagnostics["lambda_g"])
    assert scales[0] == 4.0 and scales[-1] == 1.0 and scales == sorted(scales, reverse=True)
    policy.reset(*env.reset(seed=0))
    obs, info = env.reset(seed=0)
    policy.reset(obs, info)
    policy.act(obs, info)
    assert policy.diagnostics["lambda_g"] == 4.0


@pytest.mark.parametrize("env_id", ["Planar3DoF-v0", "FreeCamera6DoF-v0"])
def test_pbvs_oracle_converges(env_id):
    results = run(env_id, "pbvs", "random", max_steps=400, image_size=(32, 32))
    for r in results:
        # the stop rule ends the exponential decay at 2.5e-4 m/s per axis, gain 2/s
        assert r.success and r.stop_reason == "converged"
        assert r.final_translation_error < 2.2e-4 and r.final_rotation_error < 0.02


def test_controllers_reset_clears_state():
    env = make_env("Planar3DoF-v0", 50, image_size=(40, 40))
    policy = photometric()
    spec = get_scenario("random").episodes(count=2)
    a = run_episode(env, policy, spec[0])
    b = run_episode(env, policy, spec[1])
    c = run_episode(env, photometric(), spec[1])
    assert (a.seed, b.seed) == (spec[0].seed, spec[1].seed)
    assert a.initial_pose_error != b.initial_pose_error  # two starts: a kept state would show
    assert b.final_pose_error == c.final_pose_error


@pytest.fixture(params=["photometric", "smm", "pgm"])
def reset_photometric(request):
    env = make_env("Planar3DoF-v0", 10, image_size=(40, 40))
    obs, info = env.reset(seed=0)
    policy = make_controller(request.param)
    policy.reset(obs, info)
    return policy, obs, info


@pytest.mark.parametrize(
    "image, message",
    [
        (np.zeros((40, 41, 1), np.uint8), r"shape \(40, 40\)"),
        (np.zeros((40, 40, 1), np.float32), "uint8"),
        ([[0]], "uint8"),
    ],
)
def test_bad_images_raise(reset_photometric, image, message):
    policy, obs, info = reset_photometric
    with pytest.raises(ValueError, match=message):
        policy.act({**obs, "image": image}, info)


def test_bad_reset_input(reset_photometric):
    _, obs, info = reset_photometric
    with pytest.raises(ValueError, match="desired_image"):
        photometric().reset({"image": obs["image"]}, info)
    with pytest.raises(ValueError, match="desired_depth"):
        photometric().reset(obs, {**info, "desired_depth": 0.0})
    with pytest.raises(ValueError, match="camera"):
        photometric().reset(obs, {})
    with pytest.raises(RuntimeError, match="reset"):
        photometric().act(obs, info)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"gain": 0.0}, "gain"),
        ({"gain": -1.0}, "gain"),
        ({"mu": -0.1}, "mu"),
        ({"interaction": "sideways"}, "interaction"),
        ({"border": 1}, "border"),
    ],
)
def test_bad_photometric_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        photometric(**kwargs)


def test_registry():
    assert {"photometric", "pbvs"} <= set(CONTROLLERS)
    assert make_controller("pbvs", gain=3.0).gain == 3.0
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("magic")
    with pytest.raises(ValueError, match=r"bad parameters \{'speed': 1\}.*it takes: gain"):
        make_controller("pbvs", speed=1)


def test_a_type_error_inside_a_factory_is_a_bug_with_its_traceback(monkeypatch):
    """A bad keyword is the user's error (ValueError); a TypeError raised inside a factory
    is the factory's bug and surfaces as it is."""
    from smm_gym.controllers import registry

    def broken(gain: float = 1.0):
        return len(gain)  # TypeError: object of type 'float' has no len()

    monkeypatch.setitem(registry.CONTROLLERS, "broken", (broken, "a factory with a bug"))
    with pytest.raises(TypeError, match="has no len") as caught:
        make_controller("broken")
    assert caught.traceback[-1].name == "broken"
    with pytest.raises(ValueError, match="bad parameters"):
        make_controller("broken", speed=2)


def test_registry_overrides():
    assert math.isfinite(make_controller("photometric", gain=10.0).law.gain)
    # a variant may be renamed: the controller's own ``name`` is an override like any other
    variant = make_controller("smm", name="smm@nu3", dof=3.0)
    assert variant.name == "smm@nu3" and np.all(variant.feature.model.bank().dof == 3.0)
