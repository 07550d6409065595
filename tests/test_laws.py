"""Control laws: Gauss-Newton, two-stage and adaptive Levenberg-Marquardt."""

from __future__ import annotations

import numpy as np
import pytest

from smm_gym.controllers.features.photometric import photometric
from smm_gym.controllers.laws.control_laws import (
    AdaptiveLevenbergMarquardt,
    GaussNewton,
    LevenbergMarquardt,
    make_law,
)
from smm_gym.evaluation.harness import make_env
from smm_gym.evaluation.scenarios import get_scenario


def test_laws_on_a_linear_problem():
    rng = np.random.default_rng(0)
    L, e = rng.normal(size=(50, 6)), rng.normal(size=50)
    H, g = L.T @ L, L.T @ e
    np.testing.assert_allclose(
        GaussNewton(2.0).velocity(H, g, 0), -2.0 * np.linalg.lstsq(L, e, rcond=None)[0], rtol=1e-10
    )
    lm = LevenbergMarquardt(gain=1.0, mu=0.5, mu_final=0.0, mu_switch_iteration=3)
    np.testing.assert_allclose(lm.velocity(H, g, 5), GaussNewton(1.0).velocity(H, g, 0))
    damped = lm.velocity(H, g, 0)
    np.testing.assert_allclose((H + 0.5 * np.diag(np.diag(H))) @ damped, -g, rtol=1e-10)
    assert lm.state(0)["mu"] == 0.5 and lm.state(3)["mu"] == 0.0


def servo(law, residual, jacobian, x, steps, dt=0.04):
    """The servo loop of ``DirectServo`` on a residual of the pose ``x``: a rejected step is
    undone. Returns the costs before each step."""
    law.reset(dt)
    applied, costs = np.zeros_like(x), []
    for k in range(steps):
        e, L = residual(x), jacobian(x)
        costs.append(float(e @ e))
        if law.review(costs[-1]):
            H, g = L.T @ L, L.T @ e
            applied = law.velocity(H, g, k)
            law.taken(applied, H, g)
        else:
            applied = -applied
            law.taken(applied, None, None)
        x = x + applied * dt
    return np.array(costs)


def test_adaptive_lm_accepts_exact_predictions_and_lowers_its_damping():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(40, 6))
    law = AdaptiveLevenbergMarquardt(gain=20.0, mu=0.01, release_ratio=1.0)
    costs = servo(law, lambda x: A @ x, lambda x: A, rng.normal(size=6), 3)
    # a linear residual: each decrease is the predicted one (rho = 1): mu / 3 per reviewed step
    assert law.damping == pytest.approx(0.01 / 9) and law.rejections == 0
    costs = servo(law, lambda x: A @ x, lambda x: A, rng.normal(size=6), 80)
    assert costs[-1] < 1e-12 * costs[0] and law.damping == law.mu_min


def test_adaptive_lm_rejects_a_step_that_raised_the_cost_and_raises_its_damping():
    # gain * dt = 3: the undamped step overshoots to -2 x, four times the cost
    law = AdaptiveLevenbergMarquardt(gain=75.0, mu=0.01, release_ratio=1.0)
    law.reset(0.04)
    H, g = np.eye(2), np.array([1.0, -1.0])
    law.review(2.0)
    law.taken(law.velocity(H, g, 0), H, g)
    assert not law.review(8.0)
    assert law.damping == pytest.approx(0.02) and law.rejections == 1
    law.taken(np.zeros(2), None, None)  # the undo: nothing to review after it
    assert law.review(2.0) and law.damping == pytest.approx(0.02)
    law.taken(law.velocity(H, g, 1), H, g)
    assert not law.review(7.0) and law.damping == pytest.approx(0.08)  # nu doubled
    costs = servo(law, lambda x: x, lambda x: np.eye(2), np.array([1.0, -1.0]), 200)
    assert costs[-1] < 1e-10 * costs[0] and law.rejections > 2
    # Gauss-Newton at the same gain diverges
    gn = servo(GaussNewton(75.0), lambda x: x, lambda x: np.eye(2), np.array([1.0, -1.0]), 20)
    assert gn[-1] > gn[0]


def test_adaptive_lm_is_plain_lm_until_the_cost_has_fallen():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(40, 6))
    law = AdaptiveLevenbergMarquardt(gain=5.0, mu=0.01, release_ratio=0.01)
    costs = servo(law, lambda x: A @ x, lambda x: A, rng.normal(size=6), 5)
    assert costs[-1] > 0.01 * costs[0] and law.damping == 0.01 and not law.released
    costs = servo(law, lambda x: A @ x, lambda x: A, rng.normal(size=6), 60)
    assert costs[-1] < 1e-4 * costs[0] and law.released and law.damping < 1e-4
    # before the release a step that raised the cost is taken, not undone
    law = AdaptiveLevenbergMarquardt(gain=75.0, mu=0.01, release_ratio=0.01)
    law.reset(0.04)
    H, g = np.eye(2), np.array([1.0, -1.0])
    law.review(2.0)
    law.taken(law.velocity(H, g, 0), H, g)
    assert law.review(8.0) and law.damping == 0.01 and law.rejections == 0


def test_a_servo_undoes_a_rejected_step_back_to_the_same_pose():
    """Through DirectServo and the env: the step after a rejection returns the camera to the
    pose the rejected step started from."""
    spec = get_scenario("paper-table1").episodes()[0]
    env = make_env("Planar3DoF-v0", 60)
    observation, info = env.reset(
        seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
    )
    controller = photometric(law="adaptive-lm")
    # overshooting from the first step: steps get rejected
    controller.law = AdaptiveLevenbergMarquardt(gain=150.0, release_ratio=1.0)
    controller.reset(observation, info)
    poses, rejections = [info["camera_pose"]], []
    for _ in range(40):
        action = controller.act(observation, info)
        observation, _, terminated, truncated, info = env.step(action)
        poses.append(info["camera_pose"])
        rejections.append(controller.diagnostics["rejections"])
        if terminated or truncated:
            break
    undone = [k for k in range(1, len(rejections)) if rejections[k] > rejections[k - 1]]
    assert undone, "no step was rejected"
    for k in undone:  # act k undid act k - 1: pose k + 1 is pose k - 1
        np.testing.assert_allclose(poses[k + 1], poses[k - 1], atol=1e-9)


def test_law_errors_name_the_value():
    with pytest.raises(ValueError, match="adaptive-lm"):
        make_law("nielsen", 30.0)
    with pytest.raises(ValueError, match="mu=0"):
        AdaptiveLevenbergMarquardt(mu=0.0)
    with pytest.raises(ValueError, match="release_ratio must be in"):
        AdaptiveLevenbergMarquardt(release_ratio=0.0)
    with pytest.raises(RuntimeError, match="reset"):
        AdaptiveLevenbergMarquardt().taken(np.zeros(2), np.eye(2), np.zeros(2))
    with pytest.raises(ValueError, match="info\\['dt'\\]"):
        AdaptiveLevenbergMarquardt().reset(None)


def test_adaptive_lm_hands_back_to_plain_lm_at_its_handback_damping():
    law = AdaptiveLevenbergMarquardt(gain=75.0, mu=0.01, release_ratio=1.0, handback=0.05)
    law.reset(0.04)
    H, g = np.eye(2), np.array([1.0, -1.0])
    law.review(2.0)
    law.taken(law.velocity(H, g, 0), H, g)
    assert not law.review(8.0) and law.damping == pytest.approx(0.02)  # below the handback
    law.taken(np.zeros(2), None, None)
    assert law.review(2.0)
    law.taken(law.velocity(H, g, 1), H, g)
    assert not law.review(7.0)  # 0.08 >= 0.05: back to LM at mu, the rule re-armed
    assert law.damping == 0.01 and not law.released and law.handbacks == 1
    assert law.state(2)["handbacks"] == 1
    # the same sequence without a handback keeps the raised damping
    plain = AdaptiveLevenbergMarquardt(gain=75.0, mu=0.01, release_ratio=1.0)
    plain.reset(0.04)
    for k, raised in enumerate((8.0, 7.0)):
        plain.review(2.0)
        plain.taken(plain.velocity(H, g, k), H, g)
        plain.review(raised)
        plain.taken(np.zeros(2), None, None)
    assert plain.damping == pytest.approx(0.08) and plain.handbacks == 0 and plain.released
    with pytest.raises(ValueError, match="handback must be None or a damping in"):
        AdaptiveLevenbergMarquardt(mu=0.01, handback=0.01)
    with pytest.raises(ValueError, match="handback applies to law='adaptive-lm' only"):
        make_law("lm", 30.0, handback=1.0)


def _interaction_calls(controller, env_id: str, steps: int) -> list[tuple[bool, int]]:
    """(law released before the step, L computations in the step) for each step."""
    spec = get_scenario("paper-table1").episodes()[0]
    env = make_env(env_id, steps)
    observation, info = env.reset(
        seed=spec.seed, options=spec.reset_options(env.unwrapped.default_desired_pose)
    )
    controller.reset(observation, info)
    calls = []
    current_interaction = controller.feature.interaction
    controller.feature.interaction = lambda *a: calls.append(1) or current_interaction(*a)
    phases = []
    for _ in range(steps):
        released, before = controller.law.released, len(calls)  # the state the next act reads
        observation, _, terminated, truncated, info = env.step(controller.act(observation, info))
        phases.append((released, len(calls) - before))
        if terminated or truncated:
            break
    return phases


def test_mean_then_desired_uses_the_mean_until_the_law_is_released():
    """``interaction="mean-then-desired"``: L from the current image on every step before the
    adaptive rule is released, never after (L* is reused)."""
    phases = _interaction_calls(
        photometric(law="adaptive-lm", interaction="mean-then-desired"), "Planar3DoF-v0", 200
    )
    assert {calls for released, calls in phases if not released} == {1}
    assert {calls for released, calls in phases if released} == {0}
    with pytest.raises(ValueError, match="needs law='adaptive-lm', got LevenbergMarquardt"):
        photometric(law="lm", interaction="mean-then-desired")


def test_current_if_planar_takes_the_current_image_only_where_the_axes_keep_the_depth():
    """``interaction="current-if-planar"``: on Planar3DoF (vx, vy, wz keep Z*) L from the
    current image on every step, after the adaptive rule's release too; on the 6-DOF env it is
    ``"mean-then-desired"`` (none after the release)."""
    planar = _interaction_calls(
        photometric(law="adaptive-lm", interaction="current-if-planar"), "Planar3DoF-v0", 200
    )
    assert any(released for released, _ in planar) and {c for _, c in planar} == {1}
    free = _interaction_calls(
        photometric(law="adaptive-lm", interaction="current-if-planar"), "FreeCamera6DoF-v0", 200
    )
    assert {c for released, c in free if not released} == {1}
    assert {c for released, c in free if released} == {0}
    with pytest.raises(ValueError, match=r"'current-if-planar' switches.*got LevenbergMarquardt"):
        photometric(law="lm", interaction="current-if-planar")
