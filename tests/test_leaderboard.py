"""Leaderboard summary on hand-made records, the files it writes, README update, CLI."""

import csv
import math

import pytest

from smm_gym.cli import main
from smm_gym.evaluation import leaderboard
from smm_gym.evaluation.leaderboard import (
    README_END,
    README_START,
    SUITES,
    build,
    suite_tasks,
    summarize,
)
from smm_gym.evaluation.reproduce import markdown, reproduce
from smm_gym.evaluation.results import KEY_FIELDS, read_records
from smm_gym.evaluation.runner import evaluate, run_tasks, stored_records, tasks_for
from smm_gym.evaluation.scenarios import SCENE_CELL_SCENES


def record(controller, success, t_mm, r_deg, iterations, episode=0, privileged=False):
    return {
        "env": "smm_gym/Planar3DoF-v0",
        "scenario": "paper-table1",
        "controller": controller,
        "episode": episode,
        "seed": episode,
        "config": "x",
        "success": success,
        "success_inria": success,
        "success_cns": True,
        "final_translation_error": t_mm / 1e3,
        "final_rotation_error": r_deg,
        "iterations": iterations,
        "ms_per_step": 2.0,
        "privileged": privileged,
        "initial_translation_error": 0.3,
        "initial_visible_fraction": 0.8,
    }


def test_summary_by_hand():
    records = [
        record("a", True, 1.0, 0.01, 10, 0),
        record("a", True, 3.0, 0.03, 30, 1),
        record("a", False, 900.0, 40.0, 800, 2),
        record("b", False, 5.0, 1.0, 5, 0),
    ]
    rows = {r["controller"]: r for r in summarize(records)}
    a = rows["a"]
    assert a["episodes"] == 3 and a["success"] == pytest.approx(2 / 3)
    assert a["success_cns"] == 1.0
    mean, half = a["final_t_mm"]
    # over the two successes: mean 2, s = sqrt(2), t(0.975, 1) = 12.706
    assert mean == pytest.approx(2.0) and half == pytest.approx(12.706205)  # s/sqrt(n) = 1
    assert a["iterations"] == 20
    assert rows["b"]["success"] == 0.0 and math.isnan(rows["b"]["final_t_mm"][0])


def test_build_writes_every_file_and_updates_the_readme(tmp_path, check_figure):
    records = evaluate(
        "pbvs",
        "Planar3DoF-v0",
        "paper-table1",
        episodes=2,
        env_kwargs={"image_size": (32, 32)},
        max_steps=200,
    )
    records += evaluate(
        "ibvs",
        "Planar3DoF-v0",
        "paper-table1",
        episodes=2,
        env_kwargs={"image_size": (32, 32)},
        max_steps=200,
    )
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\n{README_START}\nold\n{README_END}\n\nafter\n")
    written = build(records, tmp_path / "out", readme=readme)
    for key in ("markdown", "headline", "comparisons", "csv", "displacement", "overlap"):
        assert written[key].exists() and written[key].stat().st_size > 0
    assert written["panel"].exists() and written["readme"].exists()
    text = readme.read_text()
    assert "old" not in text and text.endswith("after\n")
    assert "| pbvs (oracle) | 100 [100, 100] | 100 [100, 100] |" in text  # the compact headline
    assert "Test split, 1 cells, 4 episodes" in text
    assert "nothing to compare" in (tmp_path / "out" / "comparisons.md").read_text()  # oracles
    rows = list(csv.DictReader(written["csv"].open()))
    assert {r["controller"] for r in rows} == {"pbvs", "ibvs"}
    for key in ("displacement", "overlap", "panel"):
        check_figure(written[key])
    with pytest.raises(ValueError, match="no records"):
        build([], tmp_path / "empty")


def test_sweep_records_get_a_success_versus_severity_figure(tmp_path, check_figure):
    records = []
    for scenario, successes in (("occlusion-0.1", (1, 1)), ("occlusion-0.3", (1, 0))):
        for episode, ok in enumerate(successes):
            r = record("photometric-robust", bool(ok), 0.5, 0.01, 50, episode)
            records.append({**r, "env": "smm_gym/FreeCamera6DoF-v0", "scenario": scenario})
    written = build(records, tmp_path)
    figure = written["occluder_coverage"]
    assert figure.name == "success_vs_occluder_coverage.png"
    check_figure(figure)
    assert "lighting_severity" not in written


def test_the_test_suites_run_only_test_cells_with_tuned_and_published_rows():
    from smm_gym.controllers.settings import PUBLISHED, TUNED
    from smm_gym.evaluation.splits import TEST, split_of_scene

    for suite in ("quick", "full"):
        tasks = suite_tasks(suite)
        assert all(t.spec.seed in TEST.start_seeds for t in tasks)
        scenes = {t.env_kwargs["texture"] for t in tasks if "texture" in t.env_kwargs}
        assert scenes and {split_of_scene(s) for s in scenes} == {"test"}
        scenes_3d = {t.env_kwargs["scene"] for t in tasks if "scene" in t.env_kwargs}
        assert scenes_3d and {split_of_scene(s) for s in scenes_3d} == {"test"}
        assert all(t.scenario.startswith("test-") for t in tasks)
    controllers, cells = SUITES["quick"]
    for name in controllers:
        base, _, setting = name.partition("@")
        assert setting != "tuned" or (TUNED / f"{base}.json").is_file()
        assert setting != "published" or base in PUBLISHED
    assert {"smm@tuned", "photometric@published", "ibvs", "pbvs"} <= set(controllers)
    assert {c.env for c in cells} == {
        "FreeCamera6DoF-v0",
        "Planar3DoF-v0",
        "UR5Tabletop-v0",
        "FreeCamera6DoF-Scene-v0",
    }
    # 13 rows x (5 scenes x 8 shells on the 6-DOF camera, 2 x 8 planar, 4 UR5 starts, 6 3-D)
    assert len(suite_tasks("quick")) == 13 * (40 + 16 + 4 + 6) == 858
    full = {t.scenario for t in suite_tasks("full")}
    assert {f"test-shells-{s}" for s in TEST.scenes()} <= full  # every test cell
    assert {f"test-table2-{s}" for s in TEST.scenes()} <= full
    assert {f"test-scene-shells-{s}" for s in SCENE_CELL_SCENES["test"]} <= full
    with pytest.raises(ValueError, match="unknown suite"):
        suite_tasks("huge")


@pytest.mark.parametrize("suite", ["occlusion", "lighting"])
def test_sweep_suites_cover_every_severity_for_plain_and_robust_servos(suite):
    tasks = suite_tasks(suite)
    controllers = {t.controller for t in tasks}
    assert {"smm", "pgm", "photometric", "smm-robust", "pgm-robust"} <= controllers
    assert len({t.scenario for t in tasks}) == 6 and len(tasks) == 6 * 10 * len(controllers)


def test_paper_suite_builds_every_cell():
    """Every (controller, env, scenario) cell of the paper suite fits (tasks_for checks it)."""
    tasks = suite_tasks("paper")
    cells = {(t.env_id, t.scenario) for t in tasks}
    assert ("smm_gym/FreeCamera6DoF-v0", "lookat") in cells
    assert ("smm_gym/UR5Tabletop-v0", "paper-table3") in cells
    controllers, suite_cells = SUITES["paper"]
    expected = sum(
        len(controllers) * len(tasks_for("pbvs", c.env, c.scenario, episodes=c.episodes))
        for c in suite_cells
    )
    expected += sum(
        len(tasks_for("pbvs", c.env, c.scenario, episodes=c.episodes))
        for _, c in (*leaderboard.VARIANTS["paper"], *leaderboard.LEARNED["paper"])
    )
    assert len(tasks) == expected == 3447


def test_cli_leaderboard_from_stored_records_and_run_output(tmp_path, capsys, run_pbvs):
    out = tmp_path / "runs.jsonl"
    assert run_pbvs("--episodes", "2", "--output", str(out)) == 0
    assert len(read_records(out)) == 2
    assert main(["leaderboard", "--from", str(out), "--dir", str(tmp_path / "board")]) == 0
    assert (tmp_path / "board" / "leaderboard.md").read_text().count("pbvs") >= 1
    assert "leaderboard.csv" in capsys.readouterr().out


def test_cli_records_an_animation(tmp_path, run_pbvs):
    assert run_pbvs("--episodes", "1", "--max-steps", "20", "--record", str(tmp_path)) == 0
    (gif,) = tmp_path.glob("*.gif")
    assert gif.read_bytes()[:6] == b"GIF89a"


def test_reproduce_table1_markdown():
    results = reproduce("paper-table1", ("pbvs",), max_steps=300)
    text = markdown("paper-table1", results)
    assert "| 1 | 0.3000, 0.3000, 0.000 | 2.100, 8.300, 0.000 |" in text
    assert "| pbvs | 5/5 |" in text
    with pytest.raises(ValueError, match="unknown table"):
        reproduce("table9")


def test_stored_records_pick_a_suites_episodes_of_this_version():
    tasks = suite_tasks("lighting", ("pbvs",))
    fake = [dict(zip(KEY_FIELDS, t.key("pbvs"), strict=True)) for t in tasks[:3]]
    older = {**fake[0], "config": "0123456789ab"}  # the same episode, another version's run
    other = {**fake[1], "scenario": "shells"}
    found, missing = stored_records(tasks, [older, other, *fake])
    assert found == fake and missing == len(tasks) - 3
    assert stored_records(suite_tasks("lighting", ("ibvs",)), fake) == ([], len(tasks))


def test_cli_rebuilds_one_suite_from_a_shared_store(tmp_path, monkeypatch, capsys, run_pbvs):
    """``--from`` with ``--suite`` leaves out the store's other episodes, and each suite's
    tables go to their own directory by default (results/, results/SUITE)."""
    monkeypatch.chdir(tmp_path)
    store = tmp_path / "store.jsonl"
    assert run_pbvs("--episodes", "1", "--output", str(store)) == 0  # not a lighting episode
    run_tasks(suite_tasks("lighting", ("pbvs",))[:2], output=store)
    argv = ["leaderboard", "--from", str(store), "--controllers", "pbvs"]
    assert main([*argv, "--suite", "lighting"]) == 0
    assert "58 episodes of the 'lighting' suite are not stored" in capsys.readouterr().out
    table = (tmp_path / "results" / "lighting" / "leaderboard.md").read_text()
    assert "FreeCamera6DoF-v0" in table and "Planar3DoF" not in table
    assert not (tmp_path / "results" / "leaderboard.md").exists()
    assert main(argv) == 0  # no suite: every stored record, into results/
    assert "Planar3DoF" in (tmp_path / "results" / "leaderboard.md").read_text()
    assert main([*argv, "--suite", "occlusion"]) != 0
    assert "holds no episode of the 'occlusion' suite" in capsys.readouterr().err


def test_a_learned_row_names_few_training_scenes_and_counts_many(monkeypatch):
    from smm_gym.evaluation import leaderboard

    row = {"controller": "posereg", "privileged": False}
    monkeypatch.setattr(leaderboard, "trained_scenes", lambda name: ("camera",))
    assert leaderboard.row_label(row) == "posereg (trained on camera)"
    monkeypatch.setattr(leaderboard, "trained_scenes", lambda name: tuple(map(str, range(512))))
    assert leaderboard.row_label(row) == "posereg (trained on 512 scenes)"


def test_the_compact_headline_keeps_one_row_per_method_at_its_tuned_setting():
    from smm_gym.evaluation.leaderboard import compact_headline

    base = {"env": "e", "scenario": "s", "iterations": 10, "ms_per_step": 1.0}
    records = [
        {**base, "controller": name, "episode": i, "success": ok, "success_1cm": ok}
        | {"success_inria": ok, "final_translation_error": 0.0, "final_rotation_error": 0.0}
        for name, outcomes in (("pgm@tuned", (1, 1)), ("pgm@published", (1, 0)), ("pbvs", (1, 1)))
        for i, ok in enumerate(map(bool, outcomes))
    ]
    rows = [line for line in compact_headline(records).splitlines() if line.startswith("| ")]
    assert [row.split("|")[1].strip() for row in rows[1:]] == ["pbvs", "pgm"]
