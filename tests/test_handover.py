"""The hand-over from a far-field pose regressor to a direct servo: when, to whom, bad input."""

import numpy as np
import pytest

from smm_gym.controllers.handover import HandOver


class Far:
    """Predicts a pose error that shrinks by half each call, from 10 cm and 10 deg."""

    name, privileged = "far", False

    def reset(self, observation, info):
        self.error = np.array([0.1, 0, 0, np.radians(10), 0, 0])
        self.diagnostics = {}

    def predict(self, observation):
        self.error = self.error / 2
        return self.error

    def act_on_estimate(self, error, start):
        self.diagnostics = {"who": "far"}
        return np.full(6, 1.0)


class Near:
    name, privileged = "near", False

    def __init__(self):
        self.resets = []

    def reset(self, observation, info):
        self.resets.append((observation["image"][0, 0, 0], dict(info)))
        self.diagnostics = {}

    def act(self, observation, info):
        self.diagnostics = {"who": "near"}
        return np.full(6, 2.0)


def test_the_far_policy_acts_until_its_estimate_is_within_the_radius_then_the_near_one():
    near = Near()
    policy = HandOver(Far(), near, translation=0.02, rotation_deg=2.0)
    assert policy.name == "far+near"
    observation = {"image": np.zeros((4, 4, 1), np.uint8), "desired_image": None}
    policy.reset(observation, {"camera": "K", "desired_depth": 2.0})
    actions = []
    for step in range(5):
        observation = {"image": np.full((4, 4, 1), step, np.uint8), "desired_image": None}
        actions.append(policy.act(observation, {"pose_error": step})[0])
    # predictions 5 cm and 5 deg, 2.5 and 2.5, then 1.25 and 1.25: within 2 cm and 2 deg
    assert actions == [1.0, 1.0, 2.0, 2.0, 2.0] and policy.handed_over_at == 2
    assert policy.diagnostics == {"who": "near", "handed_over": True}
    (image0, _), (image, at_hand_over) = near.resets  # at reset, then on the step-2 image
    assert image0 == 0
    assert image == 2 and at_hand_over == {"camera": "K", "desired_depth": 2.0, "pose_error": 2}
    policy.reset(observation, {"camera": "K"})  # a new episode starts with the far policy
    assert policy.handed_over_at is None and policy.act(observation, {})[0] == 1.0


def test_bad_hand_overs_are_refused():
    with pytest.raises(ValueError, match="'near' has no predict\\(observation\\)"):
        HandOver(Near(), Near())
    with pytest.raises(ValueError, match="translation \\(m\\) must be a positive number, got 0"):
        HandOver(Far(), Near(), translation=0)
    oracle = Near()
    oracle.privileged = True
    with pytest.raises(ValueError, match="privileged"):
        HandOver(Far(), oracle)


def test_the_registered_hand_over_of_the_shipped_regressor_finishes_with_smm():
    pytest.importorskip("torch")
    from smm_gym.controllers.registry import CONTROLLERS, make_controller
    from smm_gym.evaluation.runner import evaluate

    if "posereg-6dof+smm" not in CONTROLLERS:
        pytest.skip("the shipped posereg-6dof model is absent")
    policy = make_controller("posereg-6dof+smm")
    assert policy.far.name == "posereg-6dof" and policy.near.name == "smm@tuned"
    # the first shells start (5 cm): the regressor alone ends within 1 cm, the hand-over precise
    records = evaluate("posereg-6dof+smm", "FreeCamera6DoF-v0", "shells", episodes=1)
    assert records[0]["success"]  # precise: the direct servo finished
    with pytest.raises(ValueError, match="trained on the axes"):  # before any episode runs
        evaluate("posereg-6dof+smm", "Planar3DoF-v0", "paper-table1", episodes=1)


def test_a_hand_over_naming_what_the_env_cannot_run_fails_with_the_names():
    pytest.importorskip("torch")
    from smm_gym.controllers.handover import hand_over
    from smm_gym.controllers.registry import CONTROLLERS
    from smm_gym.evaluation.harness import make_env

    with pytest.raises(ValueError, match="unknown controller 'no-such-servo'"):
        hand_over("posereg", "no-such-servo")
    if "posereg" not in CONTROLLERS:
        pytest.skip("the shipped posereg model is absent")
    policy = hand_over("posereg", "smm")  # the planar regressor on the 6-DOF camera
    env = make_env("FreeCamera6DoF-v0", 5)
    observation, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="posereg was trained on the axes \\('vx', 'vy', 'wz'\\)"):
        policy.reset(observation, info)
