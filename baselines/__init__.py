"""Reinforcement-learning baselines (installed as ``smm_gym.baselines``; needs the ``rl`` extra)."""
