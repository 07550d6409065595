"""An image policy whose action is zero at the goal by construction, as a servo law's is.

A classical law ``v = -lambda L^+ e`` stops where the error ``e`` vanishes. A CNN policy has no
such reason to: its deterministic action at the desired view is whatever the network outputs
there, and PPO seeds of ``ppo-6dof`` (recipe v7) settled at fixed poses 1-1.3 cm from the goal,
the offset drifting from update to update. ``GoalCentredCnnPolicy`` subtracts the action mean
at the goal view of the same desired image,

    mu(I, I*) = head(I, I*, I - I*) - head(I*, I*, 0),

so the goal is an equilibrium of every policy it can represent, trained or not; the
exploration noise, value function and everything else are SB3's ``CnnPolicy``.
"""

from __future__ import annotations

import torch as th
from stable_baselines3.common.distributions import DiagGaussianDistribution, Distribution
from stable_baselines3.common.policies import ActorCriticCnnPolicy, BaseModel

#: ``ServoImages``' difference channels where the current image equals the desired one.
ZERO_DIFFERENCE = 128


def goal_observation(obs: th.Tensor) -> th.Tensor:
    """The ``ServoImages`` observation (channels first: current, desired, difference, C each)
    of the goal view: the desired image as the current one, a zero difference."""
    c = obs.shape[1] // 3
    desired = obs[:, c : 2 * c]
    return th.cat([desired, desired, th.full_like(desired, ZERO_DIFFERENCE)], dim=1)


class GoalCentredCnnPolicy(ActorCriticCnnPolicy):
    """SB3's ``CnnPolicy`` on ``ServoImages`` observations, Gaussian action mean minus its value
    at the goal view (module docstring). For Box actions (diagonal Gaussian) only."""

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        if not isinstance(self.action_dist, DiagGaussianDistribution):
            raise ValueError(
                f"GoalCentredCnnPolicy needs a Box action space (a Gaussian policy), got "
                f"{self.action_space!r}"
            )
        if self.observation_space.shape[0] % 3:
            raise ValueError(
                f"GoalCentredCnnPolicy reads ServoImages observations (current, desired and "
                f"difference channels), got {self.observation_space.shape[0]} channels"
            )

    def get_distribution(self, obs: th.Tensor) -> Distribution:
        """The action distribution, its mean zero where ``I = I*``."""
        n = obs.shape[0]
        both = th.cat([obs, goal_observation(obs)])
        features = BaseModel.extract_features(self, both, self.pi_features_extractor)
        mean = self.action_net(self.mlp_extractor.forward_actor(features))
        return self.action_dist.proba_distribution(mean[:n] - mean[n:], self.log_std)

    def forward(self, obs: th.Tensor, deterministic: bool = False):
        distribution = self.get_distribution(obs)
        actions = distribution.get_actions(deterministic=deterministic)
        log_prob = distribution.log_prob(actions)
        return actions.reshape((-1, *self.action_space.shape)), self.predict_values(obs), log_prob

    def evaluate_actions(self, obs: th.Tensor, actions: th.Tensor):
        distribution = self.get_distribution(obs)
        return self.predict_values(obs), distribution.log_prob(actions), distribution.entropy()
