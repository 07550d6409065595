"""The evaluation layer: scenarios, the harness that runs any policy on any env, the runner,
metrics, the results store, the leaderboard, the results page, figures and the paper's tables
and claims. It reads the simulation (``smm_gym.envs``) and the policies
(``smm_gym.controllers``, ``smm_gym.baselines``); the simulation never reads it, the
controllers only for the ``Policy`` protocol."""
