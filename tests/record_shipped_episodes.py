"""Record one episode of each shipped learned baseline, the outcome ``test_shipped_models``
checks: ``python tests/record_shipped_episodes.py`` (after a retrained model ships)."""

import json
from pathlib import Path

from smm_gym.evaluation.runner import evaluate

#: (controller, env, scenario): the first episode of each model's first leaderboard cell
EPISODES = (
    ("ppo", "Planar3DoF-v0", "paper-table1"),
    ("posereg", "Planar3DoF-v0", "paper-table1"),
    ("ppo-6dof", "FreeCamera6DoF-v0", "paper-table2"),
    ("student-smm", "FreeCamera6DoF-v0", "paper-table2"),
    ("smm-residual", "FreeCamera6DoF-v0", "paper-table2"),
    ("posereg-6dof", "FreeCamera6DoF-v0", "paper-table2"),
)
#: The fields compared
FIELDS = (
    "success",
    "success_1cm",
    "failure",
    "stop_reason",
    "iterations",
    "final_translation_error",
    "final_rotation_error",
)
OUT = Path(__file__).with_name("data") / "shipped_episodes.json"


def outcome(controller: str, env: str, scenario: str) -> dict:
    (record,) = evaluate(controller, env, scenario, episodes=1, trajectories=False)
    return {k: record[k] for k in FIELDS}


if __name__ == "__main__":
    recorded = {c: {"env": e, "scenario": s, **outcome(c, e, s)} for c, e, s in EPISODES}
    OUT.write_text(json.dumps(recorded, indent=1) + "\n")
    print(OUT)
