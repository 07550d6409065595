"""Runs any ``Policy`` on any registered env and measures each episode the same way.

An episode runs until the env terminates (failure, or success when the env terminates on it),
the time limit, or the stop rule: the commanded twist stays below ``StopRule`` thresholds for
``patience`` consecutive steps (the controller has converged). The harness builds envs with
``terminate_on_success=False`` so that final errors are measured at convergence, not at the
first crossing of the success tolerance.
"""

from __future__ import annotations

import importlib
import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from smm_gym.envs.registration import NAMESPACE
from smm_gym.envs.servo_env import TWIST_AXES
from smm_gym.evaluation.metrics import (
    path_length,
    success_1cm,
    success_cns,
    success_inria,
    success_precise,
    velocity_smoothness,
)
from smm_gym.evaluation.policy import Policy
from smm_gym.evaluation.scenarios import EpisodeSpec
from smm_gym.geometry import so3_log


@dataclass(frozen=True)
class StopRule:
    """Converged when ``|v| <= linear`` (m/s) and ``|w| <= angular`` (rad/s) per axis for
    ``patience`` consecutive steps. The defaults (10 um and 20 urad per 0.04 s step) sit above
    the limit cycle that 8-bit image quantization leaves direct methods in (about 1.7e-4 m/s
    for the photometric controller on the ViSP scene)."""

    linear: float = 2.5e-4
    angular: float = 5e-4
    patience: int = 5


@dataclass
class EpisodeResult:
    """Figures of one episode (errors in m and deg, times in ms, path in m)."""

    env: str
    controller: str
    scenario: str
    episode: int
    label: str
    seed: int
    initial_pose_error: list[float]
    final_pose_error: list[float]
    initial_translation_error: float
    initial_rotation_error: float
    final_translation_error: float
    final_rotation_error: float
    initial_visible_fraction: float
    iterations: int
    success: bool
    success_inria: bool
    success_cns: bool
    success_1cm: bool
    steps_to_success: int | None
    failure: str | None
    stop_reason: str
    path_length: float
    velocity_smoothness: float
    ms_per_step: float
    policy_ms_per_step: float
    privileged: bool
    trajectory: dict[str, list] | None = None
    #: whether the policy read the desired view's depth map (``depth="map"``)
    reads_depth_map: bool = False

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def full_env_id(env_id: str) -> str:
    """``Planar3DoF-v0`` -> ``smm_gym/Planar3DoF-v0``; namespaced ids, Gymnasium's
    ``module:Id-v0`` and ids other packages registered without a namespace pass through."""
    if "/" in env_id or ":" in env_id or env_id in gym.registry:
        return env_id
    return f"{NAMESPACE}/{env_id}"


def check_env_id(env_id: str) -> str:
    """The full id of a registered env (``module:Id-v0`` imports ``module`` first, as
    ``gym.make`` does), or a ValueError naming it and the fix."""
    full = full_env_id(env_id)
    module, _, name = full.rpartition(":")
    if module:
        try:
            importlib.import_module(module)
        except Exception as exc:
            raise ValueError(
                f"env {env_id!r}: module {module!r} does not import ({type(exc).__name__}: "
                f"{exc}); install it or run from the directory that holds it"
            ) from None
    if name not in gym.registry:
        raise ValueError(
            f"unknown env {env_id!r}: `smm-gym list` shows the suite's ids; a plug-in's ids "
            "need its package installed or its module named as module:Id-v0"
        )
    return full


def make_env(env_id: str, max_steps: int, **env_kwargs: Any) -> gym.Env:
    """The env as the harness runs it: no termination on success, ``max_steps`` time limit.

    Gymnasium's passive checker is off: the test suite runs the full checkers on every id, and
    the passive one (Gymnasium 1.4) fails the first step of an env whose first reset raised, as
    a start the arm cannot reach does (recorded as ``invalid_start``)."""
    if not (isinstance(max_steps, int) and max_steps > 0):
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
    return gym.make(
        full_env_id(env_id),
        max_episode_steps=max_steps,
        terminate_on_success=False,
        disable_env_checker=True,
        **env_kwargs,
    )


def reset_info(env: gym.Env, info: dict[str, Any]) -> dict[str, Any]:
    """What a policy's ``reset`` receives: the env's reset ``info`` plus ``render_view``
    (``wTc -> clean observation image``), a model of the scene for controllers that learn from
    views around the goal (``pca``). Kept out of the env's own info, which vector envs pickle."""
    return {**info, "render_view": env.unwrapped.render_view}


def run_episode(
    env: gym.Env,
    policy: Policy,
    spec: EpisodeSpec,
    *,
    scenario: str = "",
    episode: int = 0,
    stop_rule: StopRule = StopRule(),
    record_trajectory: bool = True,
) -> EpisodeResult:
    """Run one episode of ``policy`` on ``env`` from ``spec`` and measure it.

    The trajectory (camera positions and theta-u per step, commanded twists, feature error
    norms from the policy's diagnostics) is kept when ``record_trajectory``.
    """
    options = spec.reset_options(env.unwrapped.default_desired_pose)
    try:
        observation, info = env.reset(seed=spec.seed, options=options)
    except ValueError as exc:  # e.g. a start the arm cannot reach: reported, not moved
        return _invalid_start(env, policy, spec, scenario, episode, exc)
    initial = info
    dt = float(info.get("dt", 0.04))
    try:
        policy.reset(observation, reset_info(env, info))
    except Exception as exc:  # a controller that cannot start fails its episode, not the run
        return _invalid_start(env, policy, spec, scenario, episode, exc, prefix="controller_error")
    linear = np.array([TWIST_AXES.index(a) < 3 for a in info["twist_axes"]])
    thresholds = np.where(linear, stop_rule.linear, stop_rule.angular)
    poses, twists, feature_errors = [_pose_row(info["camera_pose"])], [], []
    steps, quiet, policy_time, stop_reason, failure = 0, 0, 0.0, "max_steps", None
    steps_to_success = 0 if info["is_success"] else None
    start = time.perf_counter()
    while True:
        tic = time.perf_counter()
        try:
            action = np.asarray(policy.act(observation, info), dtype=np.float64)
        except Exception as exc:  # a failing controller fails its episode, not the run
            failure, stop_reason = f"controller_error: {type(exc).__name__}: {exc}", "error"
            break
        policy_time += time.perf_counter() - tic
        try:
            observation, _, terminated, truncated, info = env.step(action)
        except ValueError as exc:
            failure, stop_reason = f"invalid_action: {exc}", "error"
            break
        steps += 1
        twists.append(action.tolist())
        poses.append(_pose_row(info["camera_pose"]))
        feature_errors.append(float(policy.diagnostics.get("feature_error_norm", math.nan)))
        if info["is_success"]:
            steps_to_success = steps if steps_to_success is None else steps_to_success
        else:
            steps_to_success = None
        quiet = quiet + 1 if np.all(np.abs(action) <= thresholds) else 0
        if terminated:
            failure, stop_reason = info["failure"], "failure" if info["failure"] else "success"
            break
        if quiet >= stop_rule.patience:
            stop_reason = "converged"
            break
        if truncated:
            break
    elapsed = time.perf_counter() - start
    t0, r0 = initial["translation_error"], initial["rotation_error"]
    t, r = info["translation_error"], info["rotation_error"]
    trajectory = None
    if record_trajectory:
        trajectory = {
            "camera": poses,
            "twist": twists,
            "feature_error_norm": feature_errors,
            "desired_camera": _pose_row(initial["desired_camera_pose"]),
            "twist_axes": list(initial["twist_axes"]),
            "dt": dt,
        }
    return EpisodeResult(
        **_identity(env, policy, spec, scenario, episode),
        initial_pose_error=[float(x) for x in initial["pose_error"]],
        final_pose_error=[float(x) for x in info["pose_error"]],
        initial_translation_error=t0,
        initial_rotation_error=r0,
        final_translation_error=t,
        final_rotation_error=r,
        initial_visible_fraction=float(initial["visible_fraction"]),
        iterations=steps,
        success=success_precise(t, r) and failure is None,
        success_inria=success_inria(t0, r0, t, r) and failure is None,
        success_cns=success_cns(t0, t, r) and failure is None,
        success_1cm=success_1cm(t, r) and failure is None,
        steps_to_success=steps_to_success,
        failure=failure,
        stop_reason=stop_reason,
        path_length=path_length(np.array(poses)[:, :3]),
        velocity_smoothness=velocity_smoothness(np.array(twists), dt) if twists else 0.0,
        ms_per_step=1e3 * elapsed / max(steps, 1),
        policy_ms_per_step=1e3 * policy_time / max(steps, 1),
        privileged=bool(getattr(policy, "privileged", False)),
        trajectory=trajectory,
        reads_depth_map=bool(getattr(policy, "reads_depth_map", False)),
    )


def _identity(env, policy, spec, scenario, episode) -> dict[str, Any]:
    """The fields that name an episode."""
    return {
        "env": env.spec.id if env.spec else type(env.unwrapped).__name__,
        "controller": policy.name,
        "scenario": scenario,
        "episode": episode,
        "label": spec.label,
        "seed": spec.seed,
    }


def _invalid_start(
    env, policy, spec, scenario, episode, exc, prefix: str = "invalid_start"
) -> EpisodeResult:
    nan6 = [math.nan] * 6
    return EpisodeResult(
        **_identity(env, policy, spec, scenario, episode),
        initial_pose_error=nan6,
        final_pose_error=nan6,
        initial_translation_error=math.nan,
        initial_rotation_error=math.nan,
        final_translation_error=math.nan,
        final_rotation_error=math.nan,
        initial_visible_fraction=math.nan,
        iterations=0,
        success=False,
        success_inria=False,
        success_cns=False,
        success_1cm=False,
        steps_to_success=None,
        failure=f"{prefix}: {type(exc).__name__}: {exc}"
        if prefix != "invalid_start"
        else f"invalid_start: {exc}",
        stop_reason="error",
        path_length=0.0,
        velocity_smoothness=0.0,
        ms_per_step=0.0,
        policy_ms_per_step=0.0,
        privileged=bool(getattr(policy, "privileged", False)),
        trajectory=None,
        reads_depth_map=bool(getattr(policy, "reads_depth_map", False)),
    )


def _pose_row(pose: np.ndarray) -> list[float]:
    """Camera position (m) and theta-u (rad) in the world, rounded to 1e-9."""
    return [round(float(x), 9) for x in (*pose[:3, 3], *so3_log(pose[:3, :3]))]


def format_errors(pose_error: list[float]) -> str:
    """``t = (x, y, z) mm, r = (x, y, z) deg`` of a 6-vector pose error."""
    t = ", ".join(f"{1e3 * v:+.2f}" for v in pose_error[:3])
    r = ", ".join(f"{math.degrees(v):+.3f}" for v in pose_error[3:])
    return f"t=({t}) mm r=({r}) deg"
