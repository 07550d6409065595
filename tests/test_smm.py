"""The SMM model: fast evaluator against the direct sum, gap resolutions, gradient, errors."""

import cv2
import numpy as np
import pytest

from smm_gym.controllers.features.smm import SMMFeature, SMMModel, smm, smm_paper, smm_preset
from smm_gym.controllers.features.smm_evaluators import (
    ComponentBank,
    LowRankMixture,
    direct_mixture,
)
from smm_gym.textures import load_texture


def real_image(name: str, shape: tuple[int, int]) -> np.ndarray:
    return cv2.resize(load_texture(name), shape[::-1], interpolation=cv2.INTER_AREA)


@pytest.mark.parametrize(
    "model",
    [SMMModel(), SMMModel.paper(), SMMModel(bandwidth=1.0), SMMModel(dof=1e6)],
    ids=["default", "paper", "h1", "gaussian-limit"],
)
@pytest.mark.parametrize("texture", ["camera", "coffee"])
def test_fast_matches_direct_at_50x50(model, texture):
    image = real_image(texture, (50, 50))
    bank = model.bank()
    direct, du, dv = direct_mixture(image, bank, gradient=True)
    fast = LowRankMixture(bank, image.shape)
    values = fast.evaluate(image)
    assert np.max(np.abs(values - direct) / direct) < 1e-6
    bound = fast.error_bound(image)
    assert np.all(np.abs(values - direct) / direct <= bound + 1e-12)  # the bound holds
    gu, gv = fast.gradient(image)
    scale = max(np.abs(du).max(), np.abs(dv).max())
    assert np.abs(gu - du).max() < 1e-6 * scale and np.abs(gv - dv).max() < 1e-6 * scale


def test_fast_matches_direct_on_a_non_square_image():
    image = real_image("astronaut", (30, 44))
    bank = SMMModel().bank()
    (direct,) = direct_mixture(image, bank)
    assert (
        np.max(np.abs(LowRankMixture(bank, image.shape).evaluate(image) - direct) / direct) < 1e-6
    )


def test_direct_sum_by_hand():
    """Two lit pixels: S at a third pixel is the weighted sum of two t densities."""
    image = np.zeros((3, 4), np.uint8)
    image[0, 0], image[2, 3] = 100, 200
    model = SMMModel()
    bank = model.bank()
    (values,) = direct_mixture(image, bank)
    from scipy.stats import multivariate_t

    def density(g, point, centre):
        return multivariate_t(loc=centre, shape=bank.scale[g] * np.eye(2), df=bank.dof[g]).pdf(
            point
        )

    target = (1, 2)  # (v, u) -> point (u, v) = (2, 1)
    expected = (100 * density(100, (2, 1), (0, 0)) + 200 * density(200, (2, 1), (3, 2))) / 300
    assert values[target] == pytest.approx(expected, rel=1e-12)


def test_gap_resolutions():
    g = np.arange(256.0)
    default = SMMModel().bank()
    sigma = 1 + 2 * g / 255
    np.testing.assert_allclose(default.dof[1:], 2 * sigma[1:] / (sigma[1:] - 1))  # eq:inten_to_dof
    assert default.dof.min() == pytest.approx(3.0)  # nu >= 2 (1 + gain) / gain
    np.testing.assert_allclose(default.scale, 4.0 * sigma)  # Sigma = h^2 sigma I
    np.testing.assert_allclose(default.weight, g)  # pi ~ I
    paper = SMMModel.paper().bank()
    assert np.all(paper.weight == 1.0)
    assert np.all(paper.dof > 2.0) and paper.dof[255] == pytest.approx(2 * 255 / 254)
    np.testing.assert_allclose(paper.scale[1:], 4.0 * g[1:] / 255)
    fixed = SMMModel(dof=3.0).bank()  # the study's fixed-dof variant: nu no longer from sigma
    assert np.all(fixed.dof == 3.0)
    np.testing.assert_allclose(fixed.scale, default.scale)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"weights": "sqrt"}, "weights"),
        ({"variance": "log"}, "variance"),
        ({"bandwidth": 0.0}, "bandwidth"),
        ({"covariance": "x"}, "covariance"),
        ({"dof": 0.0}, "dof must be None"),
        ({"dof": float("inf")}, "dof must be None"),
        ({"dof": 2e6}, "dof must be None"),
    ],
)
def test_bad_model_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SMMModel(**kwargs)


def test_bad_inputs():
    bank = SMMModel().bank()
    fast = LowRankMixture(bank, (20, 20))
    with pytest.raises(ValueError, match="uint8 of shape"):
        fast.evaluate(np.zeros((20, 21), np.uint8))
    with pytest.raises(ValueError, match="uint8 of shape"):
        fast.evaluate(np.zeros((20, 20), np.float32))
    with pytest.raises(ValueError, match="all black"):
        fast.evaluate(np.zeros((20, 20), np.uint8))
    with pytest.raises(ValueError, match="tolerance"):
        LowRankMixture(bank, (20, 20), tolerance=0.0)
    with pytest.raises(ValueError, match="weights"):
        ComponentBank(np.zeros(256), np.ones(256), np.ones(256))
    with pytest.raises(ValueError, match="gain"):
        smm(gain=-1.0)
    with pytest.raises(ValueError, match="law"):
        smm(law="newton")


def test_works_at_320x240_within_bounded_memory():
    image = real_image("camera", (240, 320))
    feature = SMMFeature()
    from smm_gym.camera import Camera

    feature.setup(Camera.from_fov(320, 240, 60.0))
    s = feature.compute(image)
    assert s.shape == (feature.mask.sum(),) and np.all(s > 0)


def test_kept_forward_transforms_never_serve_another_image():
    """The gradient reuses the last evaluated image's DFTs only for that same image."""
    first, second = real_image("camera", (30, 30)), real_image("astronaut", (30, 30))
    bank = SMMModel().bank()
    shared = LowRankMixture(bank, first.shape)
    shared.evaluate(first)
    for image in (first, second):
        fresh = LowRankMixture(bank, image.shape).gradient(image)
        np.testing.assert_array_equal(shared.gradient(image), fresh)
    changed = first.copy()
    changed[3, 4] ^= 1  # one grey level: a different image
    np.testing.assert_array_equal(
        shared.gradient(changed), LowRankMixture(bank, first.shape).gradient(changed)
    )
    # the kept value (asked again by a feature's L) is the same image's, and stays unchanged
    again = shared.evaluate(changed)
    again += 1.0
    np.testing.assert_array_equal(
        shared.evaluate(changed), LowRankMixture(bank, first.shape).evaluate(changed)
    )
    np.testing.assert_array_equal(
        shared.evaluate(second), LowRankMixture(bank, first.shape).evaluate(second)
    )


def test_single_precision_is_close():
    image = real_image("camera", (40, 40))
    bank = SMMModel().bank()
    exact = LowRankMixture(bank, image.shape).evaluate(image)
    single = LowRankMixture(bank, image.shape, tolerance=1e-5, dtype=np.float32).evaluate(image)
    assert np.max(np.abs(single - exact) / exact) < 1e-4


def test_presets_are_distinct_controllers():
    assert smm().name == "smm" and smm_paper().name == "smm@paper"
    assert smm_paper().feature.model.weights == "uniform"


def test_study_presets_are_registered_and_distinct():
    from smm_gym.controllers.features.smm import SMM_PRESETS, STUDY_POINT, TUNED
    from smm_gym.controllers.registry import make_controller
    from smm_gym.evaluation.fingerprint import parameters_digest

    tuned = make_controller("smm")  # the tuned configuration
    assert (tuned.law.gain, tuned.law.mu) == (TUNED["gain"], TUNED["mu"])
    default = smm(**STUDY_POINT)  # the study's values, which its presets keep
    default.name = "smm"
    assert type(default.law).__name__ == "AdaptiveLevenbergMarquardt"
    assert default.interaction == "current-if-planar" and default.current_depth == "desired"
    assert default.depth_prior
    same = make_controller("smm@mean-depth-prior")  # the default's configuration, measured
    same.name = "smm"
    assert parameters_digest(same) == parameters_digest(default)
    current = smm(**STUDY_POINT, interaction="current")  # L at the current image: estimated Z
    assert current.current_depth == "estimated" and current.depth_prior
    current.name = "smm@at-current-depth-prior"  # the default up to 60831de
    assert parameters_digest(current) == parameters_digest(
        make_controller("smm@at-current-depth-prior")
    )
    desired = smm(interaction="desired")  # and with interaction="desired" neither applies
    assert desired.current_depth == "desired" and not desired.depth_prior
    digests = {parameters_digest(default), parameters_digest(tuned)}
    for name in SMM_PRESETS:
        preset = make_controller(f"smm@{name}")
        assert preset.name == f"smm@{name}"
        digests.add(parameters_digest(preset))
    assert len(digests) == len(SMM_PRESETS) + 2  # every preset is its own controller
    old = make_controller("smm@lm")  # the reading the shipped baselines were trained with
    assert type(old.law).__name__ == "LevenbergMarquardt" and old.interaction == "desired"
    assert old.law.damping(0) == old.law.damping(500) == 0.01
    with pytest.raises(ValueError, match="unknown SMM preset 'h3'"):
        smm_preset("h3")


def _shifted_views(texture: np.ndarray) -> list[np.ndarray]:
    """Three 100x100 views of a 140 px wide texture, 1 px apart along u."""
    big = cv2.resize(texture, (140, 100), interpolation=cv2.INTER_AREA).astype(np.float64)
    big = np.clip(np.rint(cv2.GaussianBlur(big, (0, 0), 1.5)), 0, 255).astype(np.uint8)
    return [big[:, 20 + d : 120 + d] for d in (-1, 0, 1)]


def _prediction_error(views: list[np.ndarray], normaliser: str) -> float:
    """|central difference of s - what L predicts| / |prediction| for the 1 px shift: the
    view 1 px further along u is the camera moved by depth / fx along x (column 0 of L)."""
    from smm_gym.camera import Camera

    camera = Camera.from_fov(100, 100, 80.0)
    feature = SMMFeature(normaliser=normaliser, border=25)  # 25 px: no border fall-off
    feature.setup(camera)
    feature.set_desired(views[1])
    change = (feature.compute(views[2]) - feature.compute(views[0])) / 2
    predicted = feature.interaction(views[1], 1.0)[:, 0] / camera.fx
    return float(np.linalg.norm(change - predicted) / np.linalg.norm(predicted))


def _ramp() -> np.ndarray:
    v, u = np.mgrid[0:100, 0:140]
    return np.clip(30 + 1.3 * u + 20 * np.sin(v / 9.0) * np.cos(u / 13.0), 0, 255)


@pytest.mark.parametrize("texture", ["camera", "astronaut", "coffee", "brick", "ramp", "file"])
def test_the_desired_normaliser_makes_the_gradient_the_derivative(texture, tmp_path):
    """A shift brings texture into the view and moves ``Z``; ``grad S`` (what L is built from)
    holds ``Z``: with ``normaliser="desired"`` it predicts the change of the feature, with
    ``"own"`` it misses the change of ``Z`` (measured: camera 23 % against 1.4 %, the ramp 93 %
    and retina 31 % against 0.6 %; brick, whose mass hardly moves, 6.7 % against 5.8 %);
    ``"own-exact"`` adds the term to L (camera 1.6 %, the ramp 2.0 %, retina 1.1 %)."""
    if texture == "file":  # a photograph passed as a user image file
        import skimage.data

        path = tmp_path / "retina.png"
        cv2.imwrite(str(path), cv2.cvtColor(skimage.data.retina(), cv2.COLOR_RGB2BGR))
        texture = str(path)
    image = _ramp().astype(np.uint8) if texture == "ramp" else load_texture(texture)
    views = _shifted_views(image)
    own, desired, exact = (_prediction_error(views, n) for n in ("own", "desired", "own-exact"))
    assert desired <= own + 1e-3 and exact <= own + 1e-3
    assert desired < 0.15 and exact < 0.15
    if texture in ("camera", "ramp", "file"):
        assert desired < own / 4 and exact < own / 4


def test_the_desired_normaliser_rescales_by_the_desired_mass():
    from smm_gym.camera import Camera

    desired, current = real_image("camera", (40, 40)), real_image("astronaut", (40, 40))
    camera = Camera.from_fov(40, 40, 80.0)
    own, fixed = SMMFeature(), SMMFeature(normaliser="desired")
    for feature in (own, fixed):
        feature.setup(camera)
    with pytest.raises(RuntimeError, match="set_desired"):
        fixed.compute(current)
    fixed.set_desired(desired)
    weight = SMMModel().bank().weight
    ratio = weight[current].sum() / weight[desired].sum()
    np.testing.assert_allclose(fixed.compute(current), own.compute(current) * ratio, rtol=1e-12)
    np.testing.assert_allclose(fixed.compute(desired), own.compute(desired), rtol=1e-12)
    with pytest.raises(ValueError, match="normaliser must be one of"):
        SMMFeature(normaliser="image")
    with pytest.raises(ValueError, match="all black"):
        fixed.set_desired(np.zeros((40, 40), np.uint8))
    with pytest.raises(ValueError, match="total must be a positive"):
        fixed.evaluator.evaluate(current, total=0.0)


@pytest.mark.parametrize("texture", ["brick", "grass", "gravel", "chelsea"])
@pytest.mark.parametrize("bandwidth", [2.0, 1.0, 0.5])
def test_float32_terms_change_nothing_measurable(texture, bandwidth, monkeypatch):
    """The terms transformed in float32 (ROUNDING_SHARE, chosen on camera, astronaut and coffee)
    stay within their rounding estimate of all-float64 terms and within the error bound of the
    direct sum, on photographs the share was not chosen on."""
    from smm_gym.controllers.features import smm_evaluators

    image = real_image(texture, (48, 56))
    bank = SMMModel(bandwidth=bandwidth).bank()
    mixed = LowRankMixture(bank, image.shape)
    monkeypatch.setattr(smm_evaluators, "ROUNDING_SHARE", 0.0)
    double = LowRankMixture(bank, image.shape)
    assert mixed.single_terms >= mixed.rank // 2 and double.single_terms == 0
    (direct,) = direct_mixture(image, bank)
    values, reference = mixed.evaluate(image), double.evaluate(image)
    total = float(bank.weight[image].sum())
    assert np.all(np.abs(values - reference) <= mixed.factors.rounding / total)
    relative = np.abs(values - direct) / direct
    assert np.all(relative <= mixed.error_bound(image) + 1e-12)
    if bandwidth == 2.0:
        assert relative.max() < 1e-6
    gradient, exact_gradient = np.array(mixed.gradient(image)), np.array(double.gradient(image))
    assert np.abs(gradient - exact_gradient).max() <= 1e-8 * np.abs(exact_gradient).max()
