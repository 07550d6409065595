"""smm-gym tune: one protocol, deterministic, resumable, refusing what it cannot use."""

import dataclasses
import json
from pathlib import Path

import optuna
import pytest

import smm_gym
from smm_gym.cli import main
from smm_gym.evaluation import search_spaces, tuning
from smm_gym.evaluation.splits import TUNE, split_of_scene

BUDGET, EPISODES = 3, 1


def params_of(study):
    return [t.params for t in study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    return tuning.tune(
        "pgm",
        BUDGET,
        episodes=EPISODES,
        selection_episodes=1,
        directory=tmp_path_factory.mktemp("a"),
    )


@pytest.mark.parametrize("controller", list(search_spaces.SEARCH_SPACES))
def test_every_default_is_a_point_of_its_space(controller):
    point = search_spaces.default_point(controller)
    assert point and all(
        search_spaces.SEARCH_SPACES[controller][k].contains(v) for k, v in point.items()
    )


def test_the_first_trial_is_the_default_and_the_same_seed_gives_the_same_study(
    uninterrupted, tmp_path
):
    trials = params_of(uninterrupted)
    assert len(trials) == BUDGET and trials[0] == search_spaces.default_point("pgm")
    again = tuning.tune("pgm", BUDGET, episodes=EPISODES, selection_episodes=1, directory=tmp_path)
    assert params_of(again) == trials and again.best_params == uninterrupted.best_params
    assert tuning.selection_choice(again) == tuning.selection_choice(uninterrupted)
    other = tuning.tune(
        "pgm", BUDGET, episodes=EPISODES, selection_episodes=1, directory=tmp_path / "s", seed=1
    )
    assert params_of(other)[1:] != trials[1:]


def test_an_interrupted_study_resumes_as_if_uninterrupted(uninterrupted, tmp_path, monkeypatch):
    calls = []

    def interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # Ctrl-C during the second trial's episodes
            raise KeyboardInterrupt
        return run_tasks(*args, **kwargs)

    run_tasks = tuning.run_tasks
    monkeypatch.setattr(tuning, "run_tasks", interrupted)
    with pytest.raises(KeyboardInterrupt):
        tuning.tune("pgm", BUDGET, episodes=EPISODES, selection_episodes=1, directory=tmp_path)
    monkeypatch.setattr(tuning, "run_tasks", run_tasks)
    resumed = tuning.tune(
        "pgm", BUDGET, episodes=EPISODES, selection_episodes=1, directory=tmp_path
    )
    assert [t.state for t in resumed.trials].count(optuna.trial.TrialState.FAIL) == 1
    assert params_of(resumed) == params_of(uninterrupted)  # none lost, none run twice


def test_a_killed_study_runs_its_unfinished_trial_again(tmp_path):
    tuning.tune("pgm", 1, episodes=EPISODES, selection_episodes=1, directory=tmp_path)
    # a trial left running by a kill: asked for, never told
    study = optuna.load_study(study_name="pgm", storage=f"sqlite:///{tmp_path / 'pgm'}.db")
    left = study.ask(_distributions("pgm"))
    resumed = tuning.tune(
        "pgm", BUDGET, episodes=EPISODES, selection_episodes=1, directory=tmp_path
    )
    assert resumed.trials[1].state == optuna.trial.TrialState.FAIL
    complete = params_of(resumed)
    assert len(complete) == BUDGET and complete[1] == left.params


def _distributions(controller):
    study = optuna.create_study()
    trial = study.ask()
    for name, param in search_spaces.search_space(controller).items():
        param.suggest(trial, name)
    return trial.distributions


def test_episodes_come_from_the_tune_split_only():
    tasks = tuning.tune_tasks("pgm", search_spaces.default_point("pgm"), 30)
    assert {split_of_scene(t.env_kwargs["texture"]) for t in tasks} == {"tune"}
    assert all(t.spec.seed in TUNE.start_seeds for t in tasks)
    assert len({t.env_kwargs["texture"] for t in tasks}) == len(TUNE.scenes(4)) == 21
    assert len({t.env_id for t in tasks}) == 2


def test_a_study_of_another_version_is_refused(tmp_path, monkeypatch):
    tuning.tune("pgm", 1, episodes=EPISODES, selection_episodes=1, directory=tmp_path)
    monkeypatch.setattr(smm_gym, "__version__", "9.9.9")
    with pytest.raises(ValueError, match=r"suite 0\.3\.1 .* not of suite 9\.9\.9"):
        tuning.tune("pgm", 2, episodes=EPISODES, selection_episodes=1, directory=tmp_path)


def test_bad_tuning_input(tmp_path, monkeypatch, capsys):
    with pytest.raises(ValueError, match="no search space for controller 'ppo'"):
        tuning.tune("ppo", 1, directory=tmp_path)
    with pytest.raises(ValueError, match="budget must be a whole number of trials >= 1, got 0"):
        tuning.tune("pgm", 0, directory=tmp_path)
    with pytest.raises(ValueError, match="episodes must be a whole number >= 1"):
        tuning.tune_tasks("pgm", {}, 0)
    spaces = {**search_spaces.SEARCH_SPACES, "pgm": {"no_such": search_spaces.GAIN}}
    monkeypatch.setattr(search_spaces, "SEARCH_SPACES", spaces)
    with pytest.raises(ValueError, match=r"unknown parameters \['no_such'\]"):
        search_spaces.search_space("pgm")
    assert main(["tune", "--controller", "nope", "--dir", str(tmp_path)]) == 2
    assert "no search space for controller 'nope'" in capsys.readouterr().err


def test_a_bad_range_is_refused():
    with pytest.raises(ValueError, match="bad range"):
        search_spaces.Param(0.0, 1.0, log=True)
    with pytest.raises(ValueError, match="either a range"):
        dataclasses.replace(search_spaces.LAW, low=1.0, high=2.0)


def test_published_and_tuned_settings_are_named_controllers(tmp_path, monkeypatch):
    from smm_gym.controllers import settings
    from smm_gym.controllers.registry import controller_fingerprint, make_controller

    published = make_controller("pgm@published")
    assert published.name == "pgm@published" and type(published.law).__name__ == "GaussNewton"
    assert controller_fingerprint("pgm@published") != controller_fingerprint("pgm")
    study = tuning.tune("pgm", 1, episodes=EPISODES, selection_episodes=1, directory=tmp_path)
    path = tuning.ship(tuning.tuned_configuration(study, "pgm", EPISODES, 0), tmp_path / "ship")
    monkeypatch.setattr(settings, "TUNED", path.parent)
    tuned = make_controller("pgm@tuned", gain=12.0)  # overrides still apply
    assert tuned.name == "pgm@tuned" and tuned.law.gain == 12.0
    record = settings.tuned_record("pgm")
    assert record["params"] == search_spaces.default_point("pgm") and record["suite"] == "0.3.1"
    assert record["budget"] == {"trials": 1, "episodes": EPISODES}


@pytest.mark.parametrize(
    "name, message",
    [
        ("pgm@best", "unknown setting or preset 'best' in 'pgm@best'"),
        ("ibvs@published", "'ibvs' has no published setting"),
        ("ibvs@tuned", "'ibvs' has no tuned configuration"),
    ],
)
def test_bad_settings(name, message):
    from smm_gym.controllers.registry import make_controller

    with pytest.raises(ValueError, match=message):
        make_controller(name)


def test_a_fixed_parameter_is_held_out_of_the_search(tmp_path):
    fixed = {"law": "adaptive-lm"}
    study = tuning.tune(
        "pgm", 2, episodes=EPISODES, selection_episodes=1, directory=tmp_path, fixed=fixed
    )
    assert (tmp_path / "pgm.law=adaptive-lm.db").is_file()
    assert all("law" not in p for p in params_of(study))
    record = tuning.tuned_configuration(study, "pgm", EPISODES, 0, fixed)
    assert record["params"]["law"] == "adaptive-lm" and record["fixed"] == fixed
    assert tuning.protocol("pgm", 1, 0, fixed) != tuning.protocol("pgm", 1, 0)
    with pytest.raises(ValueError, match=r"'pgm' has no parameters \['no_such'\] to fix"):
        tuning.tune("pgm", 1, directory=tmp_path, fixed={"no_such": 1})


def _study_of(values):
    """An in-memory pgm study of trials with these values (trial 0 at the defaults)."""
    study = optuna.create_study(direction="maximize")
    distributions = _distributions("pgm")
    for i, value in enumerate(values):
        params = {**search_spaces.default_point("pgm"), "gain": 30.0 + i}
        study.add_trial(
            optuna.trial.create_trial(params=params, distributions=distributions, value=value)
        )
    return study


def test_the_selection_reruns_the_finalists_and_the_default_on_more_episodes():
    study = _study_of([0.5, 0.9, 0.2, 0.8, 0.7])
    start = study.trials[0].params
    runs = []

    def evaluate(params, count):  # more episodes: the default does best, then trial 3
        runs.append((params["gain"], count))
        rate = {30.0: 0.75, 31.0: 0.6, 33.0: 0.75}[params["gain"]]
        return [{"success": i < rate * count, "iterations": 10} for i in range(count)]

    tuning._select(study, start, evaluate, 8)
    assert runs == [(30.0, 8), (31.0, 8), (33.0, 8)]  # the default, then the two best
    assert tuning.selection_choice(study) == ("0", start)  # a tie goes to the earlier trial
    assert study.best_trial.number == 1
    selection = study.user_attrs["selection"]
    assert selection["episodes"] == 8 and set(selection["scores"]) == {"0", "1", "3"}
    assert selection["seconds"] >= 0.0
    tuning._select(study, start, evaluate, 8)
    assert len(runs) == 3  # stored: not run again
    study.add_trial(
        optuna.trial.create_trial(
            params={**start, "gain": 40.0}, distributions=_distributions("pgm"), value=1.0
        )
    )
    assert tuning.selection_choice(study)[0] == "5"  # stale: the trials changed
    published = {"law": "gn", "gain": 4.0}  # outside the space: a candidate all the same

    def only_published(params, count):
        return [{"success": params.get("law") == "gn", "iterations": 10}] * count

    tuning._select(study, start, only_published, 8, published)
    assert set(study.user_attrs["selection"]["scores"]) == {"0", "1", "5", "published"}
    assert tuning.selection_choice(study) == ("published", published)


def test_a_fixed_law_drops_the_choices_the_factory_refuses_beside_it():
    space, start = tuning.held_space("smm", {"law": "lm"})
    assert "current-if-planar" in tuning.search_space("smm")["interaction"].choices
    assert space["interaction"].choices == ("desired", "current", "mean")
    assert start["interaction"] == "desired"  # the default, current-if-planar, needs adaptive-lm
    assert start["gain"] == tuning.default_point("smm")["gain"]
    with pytest.raises(ValueError, match="'dct' refuses every interaction beside"):
        tuning.held_space("dct", {"law": "adaptive-lm", "depth_prior": True})


@pytest.mark.parametrize(
    "path", sorted((Path(__file__).parents[1] / "controllers" / "tuned").glob("*.json"))
)
def test_every_shipped_tuned_configuration_is_its_committed_study_s_selection(path):
    record = json.loads(path.read_text())
    db = path.parents[2] / "results" / "tuning" / f"{record['controller']}.db"
    study = optuna.load_study(study_name=record["controller"], storage=f"sqlite:///{db}")
    again = tuning.tuned_configuration(
        study, record["controller"], record["budget"]["episodes"], record["seed"]
    )
    assert again == record  # parameters, study digest, budget, version, protocol, scores
    assert record["selection"]["episodes"] == tuning.DEFAULT_EPISODES + tuning.SELECTION_EPISODES
    assert record["protocol"] == tuning.protocol(record["controller"], 24, 0)["protocol"]
