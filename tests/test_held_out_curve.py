"""The held-out curve: every checkpoint on the tune and test shells, resumed from its store."""

from smm_gym.baselines import held_out_curve
from smm_gym.evaluation.splits import TEST


def test_each_checkpoint_is_measured_once_on_both_sides(monkeypatch, tmp_path, check_figure):
    calls = []

    def fake_evaluate(policy, env, scenario, episodes, max_steps, workers):
        calls.append((policy.args[0].name, scenario))
        hit = scenario.startswith("test-") and "step_20" in policy.args[0].name
        return [{"success": hit, "success_1cm": True} for _ in range(episodes)]

    monkeypatch.setattr(held_out_curve, "evaluate", fake_evaluate)
    folder = tmp_path / "checkpoints"
    folder.mkdir()
    for steps in (10, 20):
        (folder / f"step_{steps}.pt").write_bytes(b"weights")
    (folder / "step_30.tmp.zip").write_bytes(b"half-written")  # not a checkpoint
    points = held_out_curve.held_out_curve(tmp_path, "FreeCamera6DoF-v0")
    assert [p["steps"] for p in points] == [10, 20]
    sides = held_out_curve.curve_cells("FreeCamera6DoF-v0")
    assert (
        points[0]["test"]["episodes"] == len(TEST.scenes()) * held_out_curve.CURVE_EPISODES["test"]
    )
    assert points[1]["test"]["precise"] == 1.0 and points[0]["test"]["precise"] == 0.0
    assert points[1]["tune"]["precise"] == 0.0 and points[1]["tune"]["within_1cm"] == 1.0
    assert len(calls) == 2 * (len(sides["tune"]) + len(sides["test"]))
    # stored: a second call measures only a new checkpoint
    calls.clear()
    (folder / "step_40.pt").write_bytes(b"weights")
    again = held_out_curve.held_out_curve(tmp_path, "FreeCamera6DoF-v0")
    assert [p["steps"] for p in again] == [10, 20, 40] and again[:2] == points
    assert {name for name, _ in calls} == {"step_40.pt"}
    check_figure(held_out_curve.plot_held_out_curve(again, tmp_path / "curve.png", "t"))


def test_a_run_without_checkpoints_has_no_curve(monkeypatch, tmp_path):
    monkeypatch.setattr(held_out_curve, "evaluate", None)  # never called
    assert held_out_curve.checkpoints(tmp_path) == []
    assert held_out_curve.held_out_curve(tmp_path, "Planar3DoF-v0") == []
