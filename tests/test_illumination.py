"""The illumination field: its basis, its joint fit against synthetic lighting, its guard."""

import gymnasium as gym
import numpy as np
import pytest
import scipy.sparse as sp

from smm_gym.controllers.features.base import (
    dense_interaction,
    image_gradient,
    interior_mask,
    to_grey,
)
from smm_gym.controllers.robustness.illumination import (
    IlluminationField,
    SplitDesign,
    solve_bordered_banded,
    tent_basis,
)
from smm_gym.controllers.robustness.robust_weights import RobustWeights
from smm_gym.textures import load_texture


def switched_weights() -> RobustWeights:
    """Robust weights past their guard (the cost has fallen to a tenth): the field may engage."""
    weights = RobustWeights()
    weights(np.full(100, 10.0))
    weights(np.full(100, 1.0))
    assert weights.switched
    return weights


def desired_view(texture: str):
    env = gym.make("smm_gym/FreeCamera6DoF-v0", texture=texture).unwrapped
    obs, info = env.reset(seed=0)
    mask = interior_mask(info["camera"], None)
    grey = to_grey(obs["desired_image"])
    du, dv = image_gradient(grey)
    L = dense_interaction(du, dv, info["camera"], info["desired_depth"], mask)
    return mask, grey[mask].astype(np.float64), L


def test_tent_basis_interpolates_bilinearly():
    mask = np.zeros((30, 40), bool)
    mask[5:25, 4:36] = True
    basis = tent_basis(mask, 3)
    np.testing.assert_allclose(basis.sum(axis=1), 1.0)
    rows, cols = np.nonzero(mask)
    # a bilinear function of the pixel position is reproduced exactly by its node values
    f = lambda r, c: 2.0 + 0.5 * r - 0.25 * c + 0.01 * r * c  # noqa: E731
    r_nodes = np.linspace(rows.min(), rows.max(), 3)
    c_nodes = np.linspace(cols.min(), cols.max(), 3)
    nodes = np.array([f(r, c) for r in r_nodes for c in c_nodes])
    np.testing.assert_allclose(basis @ nodes, f(rows, cols), atol=1e-9)
    assert tent_basis(mask, 1).shape == (mask.sum(), 1)


@pytest.mark.parametrize("gain_nodes", [1, 3])
def test_split_design_products_are_the_dense_matrixs(gain_nodes):
    """``X v``, ``X^T r`` and ``X^T diag(w) X`` of the split design against the dense ``X``,
    on a mask with a hole (an occluder's pixels leave it)."""
    rng = np.random.default_rng(1)
    mask = np.ones((36, 48), bool)
    mask[10:20, 5:30] = False
    n = mask.sum()
    dense = rng.normal(size=(n, 6)) * rng.uniform(1, 50, 6)
    desired = rng.uniform(0, 255, n)
    gain = sp.csr_matrix(tent_basis(mask, gain_nodes)).multiply(desired[:, None])
    sparse = sp.hstack([gain, sp.csr_matrix(tent_basis(mask, 5))], format="csr")
    design = SplitDesign(dense, sparse)
    full = np.hstack([dense, sparse.toarray()])
    X = full / np.linalg.norm(full, axis=0)
    np.testing.assert_allclose(design.scale * np.linalg.norm(full, axis=0), 1.0)
    x, r, w = rng.normal(size=X.shape[1]), rng.normal(size=n), rng.uniform(size=n)
    np.testing.assert_allclose(design.matvec(x), X @ x, atol=1e-12)
    np.testing.assert_allclose(design.rmatvec(r), X.T @ r, atol=1e-12)
    np.testing.assert_allclose(design.gram(w), X.T @ (X * w[:, None]), atol=1e-12)
    np.testing.assert_allclose(design.gram(None), X.T @ X, atol=1e-12)


@pytest.mark.parametrize("gain_nodes, bias_nodes", [(1, 19), (3, 13), (0, 12)])
def test_bordered_banded_solve_is_the_dense_solve(gain_nodes, bias_nodes):
    """The refined field's normal equations (weighted, with the prior) solved through the
    banded bias block against ``np.linalg.solve``; the block is banded indeed."""
    mask, desired, L = desired_view("brick")
    field = IlluminationField(gain_nodes=gain_nodes, bias_nodes=bias_nodes, fine_bias_nodes=0)
    field.setup(mask, desired, L)
    rng = np.random.default_rng(2)
    normal = field._design.gram(rng.uniform(size=desired.size)) + field._prior
    rhs = rng.normal(size=normal.shape[0])
    start, bandwidth = normal.shape[0] - bias_nodes**2, bias_nodes + 1
    block = normal[start:, start:]
    distance = np.abs(np.subtract.outer(np.arange(len(block)), np.arange(len(block))))
    assert np.all(block[distance > bandwidth] == 0.0) and np.any(block[distance == bandwidth])
    np.testing.assert_allclose(
        solve_bordered_banded(normal, rhs, start, bandwidth),
        np.linalg.solve(normal, rhs),
        rtol=1e-9,
        atol=1e-9 * np.abs(np.linalg.solve(normal, rhs)).max(),
    )


@pytest.mark.parametrize("texture", ["camera", "brick", "astronaut"])
def test_joint_fit_removes_smooth_lighting_under_misregistration(texture):
    """A current image = desired + a small motion (linear model) + a gain and a smooth bias:
    the field recovers the lighting and ``correct`` returns the moved image under the desired
    lighting; a bias fitted without the motion columns absorbs part of the motion instead."""
    mask, desired, L = desired_view(texture)
    rng = np.random.default_rng(1)
    rows, cols = np.nonzero(mask)
    spot = 40.0 * np.exp(-((rows - 45.0) ** 2 + (cols - 60.0) ** 2) / (2 * 15.0**2))
    bias = 15.0 + 0.2 * (cols - 50.0) + spot
    moved = desired + L @ (rng.normal(0, 1, 6) * [6e-3, 6e-3, 6e-3, 6e-3, 6e-3, 1.5e-2])
    current = 0.85 * moved + bias
    field = IlluminationField(gain_nodes=1, bias_nodes=7, ridge=0.0, engage_correlation=-1.0)
    field.setup(mask, desired, L)
    field.estimate(current, desired, None)
    corrected = field.correct(current)
    before = np.abs(current - moved).mean()
    assert np.abs(corrected - moved).mean() < 0.06 * before
    # without the motion columns, the same basis takes part of the motion for lighting
    alone = IlluminationField(gain_nodes=1, bias_nodes=7, ridge=0.0, engage_correlation=-1.0)
    alone.setup(mask, desired, np.zeros((desired.size, 0)))
    alone.estimate(current, desired, None)
    assert np.abs(alone.correct(current) - moved).mean() > 1.5 * np.abs(corrected - moved).mean()


def test_robust_fit_does_not_take_an_occluder_for_lighting():
    mask, desired, L = desired_view("camera")
    current = 0.9 * desired + 10.0
    rows, cols = np.nonzero(mask)
    patch = (rows < 40) & (cols < 40)
    current[patch] = np.random.default_rng(3).uniform(0, 255, patch.sum())  # a textured patch
    plain = IlluminationField(engage_correlation=-1.0)
    plain.setup(mask, desired, L)
    robust = IlluminationField(engage_correlation=-1.0)
    robust.setup(mask, desired, L)
    weights = switched_weights()
    for _ in range(2):
        plain.estimate(current, desired, None)
        robust.estimate(current, desired, weights)
    plain_out, robust_out = plain.correct(current), robust.correct(current)
    assert plain.engaged and robust.engaged
    clear = ~patch
    assert np.abs(robust_out - desired)[clear].mean() < 1.0
    assert (
        np.abs(plain_out - desired)[clear].mean() > 3 * np.abs(robust_out - desired)[clear].mean()
    )


@pytest.mark.parametrize("texture", ["camera", "astronaut", "grass"])
def test_robust_fit_starts_from_the_relit_residual_under_a_large_patch(texture):
    """A quarter of an aligned, globally relit view covered by a brick patch (the Occluded
    variant's occluder): a fit started from least squares lets the bias grid absorb the patch's
    mean, which Tukey then keeps; started from the weights of the image relit by the last
    estimate it leaves the patch out, relights the clear pixels to a grey level and the patch
    stays in the corrected image for the servo's weights to reject."""
    mask, desired, L = desired_view(texture)
    rows, cols = np.nonzero(mask)
    patch = (rows >= 30) & (rows < 70) & (cols >= 20) & (cols < 60)  # 25 % of the interior
    brick = load_texture("brick").astype(np.float64)
    current = 0.85 * desired + 15.0
    current[patch] = 0.6 * brick[rows[patch] + 100, cols[patch] + 100] + 60.0
    field = IlluminationField(engage_correlation=-1.0)
    field.setup(mask, desired, L)
    weights = switched_weights()
    for _ in range(3):  # three servo iterations at the same view
        field.estimate(current, desired, weights)
    out = field.correct(current)
    clear = ~patch
    assert np.abs(out - desired)[clear].mean() < 1.0
    assert np.abs(out - desired)[patch].mean() > 20.0


def test_global_normalisation_until_the_images_are_aligned():
    mask, desired, L = desired_view("brick")
    field = IlluminationField(engage_correlation=0.7)
    field.setup(mask, desired, L)
    rng = np.random.default_rng(0)
    far = rng.permutation(desired)  # a misregistered view: unrelated grey levels
    info = field.estimate(far, desired, None)
    assert info["illumination_field"] == 0.0 and not field.engaged
    info = field.estimate(0.7 * far + 0.3 * desired, desired, None)  # correlation 0.39
    assert not field.engaged
    relit = 0.8 * (desired + rng.normal(0, 1, desired.size)) + 30.0  # aligned, relit globally
    info = field.estimate(relit, desired, None)
    assert field.engaged and info["illumination_field"] == 1.0
    field.setup(mask, desired, L)  # a new episode starts global again
    assert not field.engaged
    guarded = RobustWeights()
    halfway = 0.65 * relit + 0.35 * far  # correlation 0.83: aligned, not surely
    field.estimate(halfway, desired, guarded)  # and the weights' guard has not switched
    assert not field.engaged and not guarded.switched
    field.estimate(relit, desired, guarded)  # surely aligned (a start at the goal)
    assert field.engaged
    field.setup(mask, desired, L)
    field.estimate(halfway, desired, switched_weights())
    assert field.engaged
    field.setup(mask, desired, L)
    untouched = IlluminationField(engage_correlation=0.7, far="none")
    untouched.setup(mask, desired, L)
    lit = 0.8 * far + 30.0
    assert "photometric_gain" not in untouched.estimate(lit, desired, None)
    np.testing.assert_array_equal(untouched.correct(lit), lit)
    assert "photometric_gain" in field.estimate(lit, desired, None)
    assert not np.allclose(field.correct(lit), lit)  # the global one relights it


@pytest.mark.parametrize("texture", ["camera", "brick", "astronaut"])
def test_the_field_refines_near_the_goal_only(texture):
    """Two light spots over an aligned view: the field moves to its fine grid and follows them
    far closer than the coarse grid alone; the same spots over a view a centimetre off keep the
    coarse grid (the fit's own motion estimate is above ``refine_motion``)."""
    mask, desired, L = desired_view(texture)
    rows, cols = np.nonzero(mask)
    spots = 40.0 * np.exp(-((rows - 40.0) ** 2 + (cols - 35.0) ** 2) / (2 * 16.0**2))
    spots += 30.0 * np.exp(-((rows - 65.0) ** 2 + (cols - 70.0) ** 2) / (2 * 20.0**2))
    misfit = {}
    for fine in (0, 19):
        field = IlluminationField(fine_bias_nodes=fine, engage_correlation=-1.0)
        field.setup(mask, desired, L)
        info = field.estimate(0.9 * desired + spots, desired, None)
        assert info["illumination_refined"] == float(fine > 0)
        misfit[fine] = np.abs(field.correct(0.9 * desired + spots) - desired).mean()
    assert misfit[19] < 0.3 * misfit[0]
    moved = desired + L @ np.array([1e-2, 0, 0, 0, 1e-2, 0])
    field = IlluminationField(engage_correlation=-1.0)
    field.setup(mask, desired, L)
    assert field.estimate(0.9 * moved + spots, desired, None)["illumination_refined"] == 0.0
    assert not field.refined


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"bias_nodes": -1}, "bias_nodes must be a non-negative integer, got -1"),
        ({"gain_nodes": 1.5}, "gain_nodes must be a non-negative integer, got 1.5"),
        ({"gain_nodes": 0, "bias_nodes": 0}, "needs gain_nodes or bias_nodes above 0"),
        ({"ridge": -1.0}, "ridge must be a non-negative number, got -1.0"),
        ({"smoothness": float("nan")}, "smoothness must be a non-negative number, got nan"),
        ({"max_gain_change": 1.0}, r"max_gain_change must be in \(0, 1\), got 1.0"),
        ({"engage_correlation": 1.5}, r"engage_correlation must be in \[-1, 1\], got 1.5"),
        ({"fine_bias_nodes": 7}, r"fine_bias_nodes must be 0 \(never refine\) or above bias_nodes"),
        ({"fine_bias_nodes": -2}, "fine_bias_nodes must be a non-negative integer, got -2"),
        ({"refine_motion": 0.0}, r"refine_motion must be a positive number \(m, rad\), got 0.0"),
        ({"refine_motion": float("inf")}, "refine_motion must be a positive number"),
        ({"sure_correlation": 0.5}, r"sure_correlation must be in \[engage_correlation, 1\]"),
        ({"far": "zncc"}, "far must be one of 'affine', 'track', 'none' .* got 'zncc'"),
    ],
)
def test_bad_field_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        IlluminationField(**kwargs)


def test_bad_tent_nodes():
    with pytest.raises(ValueError, match="nodes must be a positive integer"):
        tent_basis(np.ones((5, 5), bool), 0)
