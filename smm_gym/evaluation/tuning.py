"""One tuning protocol for every controller (``smm-gym tune``), on Optuna.

- Episodes: the same ``episodes`` for every trial (common random numbers), all from the tune
  split (``smm_gym.evaluation.splits.TUNE``): its 21 scenes in turn, FreeCamera6DoF-v0 and
  Planar3DoF-v0 in turn, the ``shells`` starts (0.05-0.5 m, interleaved radii), start seeds
  from the tune range; ``TUNE_MAX_STEPS`` steps at most.
- Objective: the precise success rate (1 mm, 0.1 deg), ties broken by the median iterations
  (a term below one episode's worth).
- Sampler: TPE, reseeded from ``seed`` and the number of finished trials before each trial, so
  a resumed study samples what an uninterrupted one would have.
- The first trial is the controller's hand-chosen defaults (``default_point``). Parameters held
  fixed (the feature x law grid's law) drop the choices the factory refuses beside them
  (``held_space``).
- Selection: one best trial of few episodes is an optimistic pick (the winner's curse). The
  ``SELECTION_CANDIDATES`` best distinct trials, the start point and the published setting
  (``C@published``, where the law is not fixed) run ``SELECTION_EPISODES`` more tune episodes
  (the same sequence continued: fresh start seeds); the best objective over all their
  episodes is the study's result (``selection_choice``), ties to the start point, then the
  best trials. So a tuned configuration is never below its default or its published setting
  on these tune episodes.
- Storage: Optuna's SQLite storage ``DIR/STUDY.db`` (``study_name``), and the trials'
  episodes in ``DIR/STUDY.episodes.jsonl`` (a killed trial's finished episodes are not run
  again). A killed or interrupted study resumes: its unfinished trial runs again with the same
  parameters; no finished trial is lost or repeated. A study of another suite version or
  protocol is refused.
"""

from __future__ import annotations

import hashlib
import json
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

import smm_gym
from smm_gym.controllers.registry import controller_fingerprint, make_controller
from smm_gym.controllers.settings import PUBLISHED
from smm_gym.evaluation.harness import full_env_id
from smm_gym.evaluation.results import atomic_text, config_digest
from smm_gym.evaluation.runner import Task, run_tasks, worker_pool
from smm_gym.evaluation.scenarios import EpisodeSpec, get_scenario
from smm_gym.evaluation.search_spaces import (
    Param,
    budget_trials,
    check_fixed,
    default_point,
    search_space,
)
from smm_gym.evaluation.splits import TUNE

#: The default budget, the same for every controller: trials x episodes per trial.
DEFAULT_TRIALS = 40
DEFAULT_EPISODES = 24
#: Step cap of a tuning episode (the suites' is 800): a slow configuration scores as one that
#: fails, and the budget's time stays bounded.
TUNE_MAX_STEPS = 400
TUNE_ENVS = ("FreeCamera6DoF-v0", "Planar3DoF-v0")
#: Dead-leaves scenes (grey and colour each) beside the split's photographs and patterns.
TUNE_DEAD_LEAVES = 4
#: The score of a configuration its factory refuses (below any rate).
REFUSED = -1.0
#: The selection stage: the best distinct trials beside the start point, and their extra tune
#: episodes (the trial's own episodes count too).
SELECTION_CANDIDATES = 2
SELECTION_EPISODES = 48


def tune_tasks(
    controller: str, params: dict[str, Any], episodes: int = DEFAULT_EPISODES
) -> list[Task]:
    """The tune split's ``episodes`` of ``controller`` at ``params``."""
    if not (isinstance(episodes, int) and episodes >= 1):
        raise ValueError(f"episodes must be a whole number >= 1, got {episodes!r}")
    scenes = TUNE.scenes(TUNE_DEAD_LEAVES)
    shells = get_scenario("shells")
    built = controller_fingerprint(controller, **params)
    tasks = []
    for i in range(episodes):
        env_id = full_env_id(TUNE_ENVS[i % len(TUNE_ENVS)])
        env_kwargs = {**shells.env_kwargs, "texture": scenes[i % len(scenes)]}
        spec = EpisodeSpec(
            TUNE.start_seed(i),
            start_offset=shells.offsets[i % len(shells.offsets)],
            label=f"tune {i}",
        )
        config = config_digest(
            env_kwargs=env_kwargs,
            controller_kwargs=params,
            max_steps=TUNE_MAX_STEPS,
            scenario_version=shells.version,
            suite=smm_gym.__version__,
            controller=built,
        )
        tasks.append(
            Task(
                env_id,
                env_kwargs,
                controller,
                params,
                "tune",
                i,
                spec,
                TUNE_MAX_STEPS,
                config,
                trajectories=False,
            )
        )
    return tasks


def score(records: list[dict[str, Any]]) -> tuple[float, float, float]:
    """(objective, precise success rate, median iterations) of a trial's episodes."""
    rate = sum(bool(r["success"]) for r in records) / len(records)
    median = float(statistics.median(r["iterations"] for r in records))
    return rate - median / (TUNE_MAX_STEPS * len(records) * 2), rate, median


def held_space(controller: str, fixed: dict[str, Any]) -> tuple[dict[str, Param], dict]:
    """The search space and start point of ``controller`` with ``fixed`` held: choices its
    factory refuses beside ``fixed`` (at the defaults) are dropped, and the start point (the
    defaults) takes the first kept choice where its own is dropped."""
    start = default_point(controller)
    space = {}
    for name, param in search_space(controller).items():
        if name in fixed:
            continue
        if param.choices is not None and fixed:
            kept = tuple(c for c in param.choices if _accepted(controller, {**fixed, name: c}))
            if not kept:
                raise ValueError(f"{controller!r} refuses every {name} beside {fixed}")
            param = Param(choices=kept)
        space[name] = param
    start = {k: v for k, v in start.items() if k in space}
    for name, param in space.items():
        if param.choices is not None and start[name] not in param.choices:
            start[name] = param.choices[0]
    return space, start


def _accepted(controller: str, params: dict[str, Any]) -> bool:
    try:
        make_controller(controller, **params)
    except ValueError:
        return False
    return True


def study_name(controller: str, fixed: dict[str, Any] | None = None) -> str:
    """The study's name and file stem: ``C``, or ``C.KEY=VALUE...`` with parameters fixed."""
    return ".".join([controller, *(f"{k}={v}" for k, v in sorted((fixed or {}).items()))])


def protocol(
    controller: str, episodes: int, seed: int, fixed: dict[str, Any] | None = None
) -> dict[str, Any]:
    """What a study's trials depend on: stored with the study, checked on resume."""
    held = [sorted(fixed.items())] if fixed else []  # studies without keep their digest
    searched = held_space(controller, fixed)[0] if fixed else search_space(controller)
    space = {k: repr(v) for k, v in searched.items()}
    text = json.dumps(
        [
            *held,
            controller,
            episodes,
            seed,
            TUNE_MAX_STEPS,
            TUNE_ENVS,
            TUNE.scenes(TUNE_DEAD_LEAVES),
            get_scenario("shells").version,
            space,
        ],
        sort_keys=True,
    )
    return {
        "suite": smm_gym.__version__,
        "protocol": hashlib.sha256(text.encode()).hexdigest()[:16],
    }


def tune(
    controller: str,
    budget: int = DEFAULT_TRIALS,
    *,
    episodes: int = DEFAULT_EPISODES,
    directory: str | Path = "results/tuning",
    seed: int = 0,
    fixed: dict[str, Any] | None = None,
    selection_episodes: int = SELECTION_EPISODES,
    workers: int = 1,
    ray_address: str | None = None,
    progress: Callable[[int, int, float], None] | None = None,
):
    """Run (or resume) the study of ``controller`` until ``budget`` trials have finished;
    return the ``optuna.Study``. ``fixed`` holds parameters out of the search (the feature x
    law grid fixes the law). ``selection_episodes`` (>= 0) per candidate in the selection stage.
    ``progress(done, budget, best)`` after each trial."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    budget = budget_trials(budget)
    if isinstance(selection_episodes, bool) or not (
        isinstance(selection_episodes, int) and selection_episodes >= 0
    ):
        raise ValueError(
            f"selection_episodes must be a whole number >= 0, got {selection_episodes!r}"
        )
    fixed = check_fixed(controller, fixed or {})
    space, start = held_space(controller, fixed)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    expected = protocol(controller, episodes, seed, fixed)
    name = study_name(controller, fixed)
    stem = directory / name
    storage = optuna.storages.RDBStorage(f"sqlite:///{stem}.db")
    try:
        with FileLock(f"{stem}.db.lock", timeout=0), worker_pool(workers) as pool:
            study = optuna.create_study(
                study_name=name,
                storage=storage,
                direction="maximize",
                load_if_exists=True,
            )
            stored = {k: study.user_attrs.get(k) for k in expected}
            if not study.trials:
                for key, value in expected.items():
                    study.set_user_attr(key, value)
                study.enqueue_trial(start)
            elif stored != expected:
                raise ValueError(
                    f"{stem}.db is a study of suite {stored['suite']} "
                    f"(protocol {stored['protocol']}), not of suite {expected['suite']} "
                    f"(protocol {expected['protocol']}): use another --dir"
                )
            _requeue_unfinished(study, storage)

            def evaluate(params: dict[str, Any], count: int) -> list[dict[str, Any]]:
                return run_tasks(
                    tune_tasks(controller, {**fixed, **params}, count),
                    output=f"{stem}.episodes.jsonl",
                    workers=workers,
                    ray_address=ray_address,
                    pool=pool,  # one set of workers for the whole study
                )

            def objective(trial: optuna.Trial) -> float:
                params = {**fixed, **{k: p.suggest(trial, k) for k, p in space.items()}}
                try:
                    make_controller(controller, **params)
                except ValueError as exc:  # a combination the factory refuses
                    trial.set_user_attr("refused", str(exc))
                    return REFUSED
                value, rate, median = score(evaluate(params, episodes))
                trial.set_user_attr("precise", rate)
                trial.set_user_attr("median_iterations", median)
                return value

            while (done := len(_finished(study))) < budget:
                study.sampler = optuna.samplers.TPESampler(seed=seed * 1_000_003 + done)
                study.optimize(objective, n_trials=1)
                if progress is not None:
                    progress(len(_finished(study)), budget, study.best_value)
            if selection_episodes:
                published = None if fixed else PUBLISHED.get(controller, (None,))[0]
                _select(study, start, evaluate, episodes + selection_episodes, published)
    except Timeout:
        raise ValueError(f"{stem}.db is being tuned by another process") from None
    return study


def _select(
    study,
    start: dict[str, Any],
    evaluate: Callable[[dict[str, Any], int], list[dict[str, Any]]],
    total: int,
    published: dict[str, Any] | None = None,
) -> None:
    """The selection stage (module docstring): the candidates' first ``total`` tune episodes
    (``evaluate(params, total)``), stored as the study's ``selection`` attribute for its
    finished trials (run again only when they change). ``published``, the controller's
    published setting, is a candidate too (``"published"``), in the space or not: the result
    is never worse than it on these episodes. ``seconds``: the stage's wall time in this run
    (episodes already in the store cost nothing)."""
    began = time.perf_counter()
    trials = [t for t in _finished(study) if t.value != REFUSED]
    digest = _trials_digest(study)
    stored = study.user_attrs.get("selection", {})
    current = {"trials_digest": digest, "episodes": total, "published": published}
    if not trials or all(stored.get(k) == v for k, v in current.items()):
        return
    chosen = [t for t in trials if t.params == start][:1]
    limit = len(chosen) + SELECTION_CANDIDATES
    for trial in sorted(trials, key=lambda t: (-t.value, t.number)):
        if len(chosen) < limit and all(trial.params != c.params for c in chosen):
            chosen.append(trial)
    candidates = {str(t.number): t.params for t in chosen}
    if published is not None:
        candidates["published"] = published
    scores = {name: score(evaluate(params, total)) for name, params in candidates.items()}
    order = list(scores)  # ties: the start point, the best trials, then the published setting
    selected = max(scores, key=lambda n: (scores[n][0], -order.index(n)))
    seconds = round(time.perf_counter() - began, 1)
    study.set_user_attr(
        "selection", {**current, "scores": scores, "selected": selected, "seconds": seconds}
    )


def selection_choice(study) -> tuple[str, dict[str, Any]]:
    """(name, parameters) of the study's result: its selection stage's choice, a trial's
    number or ``"published"`` (the best trial for a study without a current selection)."""
    selection = study.user_attrs.get("selection")
    if selection is None or selection["trials_digest"] != _trials_digest(study):
        return str(study.best_trial.number), study.best_trial.params
    name = str(selection["selected"])
    if name == "published":
        return name, dict(selection["published"])
    return name, study.trials[int(name)].params


def _trials_digest(study) -> str:
    trials = [(t.number, t.params, t.value) for t in _finished(study)]
    return hashlib.sha256(json.dumps(trials, sort_keys=True).encode()).hexdigest()[:16]


def _finished(study) -> list:
    import optuna

    return study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))


def _requeue_unfinished(study, storage) -> None:
    """Trials a killed or interrupted study left unfinished (running: none runs now, the lock
    is held; or failed) are marked failed and their parameters enqueued once, so that they
    run again."""
    import optuna

    states = optuna.trial.TrialState
    study_id = storage.get_study_id_from_name(study.study_name)
    requeued = set(study.user_attrs.get("requeued", []))
    for trial in study.get_trials(deepcopy=False, states=(states.RUNNING, states.FAIL)):
        if trial.state == states.RUNNING:
            trial_id = storage.get_trial_id_from_study_id_trial_number(study_id, trial.number)
            storage.set_trial_state_values(trial_id, states.FAIL)
        if trial.number not in requeued:
            study.enqueue_trial(trial.params)
            requeued.add(trial.number)
    study.set_user_attr("requeued", sorted(requeued))


def tuned_configuration(
    study, controller: str, episodes: int, seed: int, fixed: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The study's selected configuration as shipped data: parameters, the study's digest (its
    finished trials' parameters and values), budget, episodes, seed, suite version, protocol,
    the trial's tune score and the selection stage's scores (trial -> objective, precise rate,
    median iterations)."""
    name, params = selection_choice(study)
    selection = study.user_attrs.get("selection", {})
    trial = None if name == "published" else study.trials[int(name)]
    return {
        "controller": controller,
        "params": {**(fixed or {}), **params},
        "fixed": dict(fixed or {}),
        "trial": name,
        "tune_score": None if trial is None else trial.value,
        "tune_precise": None if trial is None else trial.user_attrs.get("precise"),
        "tune_median_iterations": None
        if trial is None
        else trial.user_attrs.get("median_iterations"),
        "selection": {
            "episodes": selection.get("episodes"),
            "scores": selection.get("scores"),
        },
        "budget": {"trials": len(_finished(study)), "episodes": episodes},
        "seed": seed,
        **protocol(controller, episodes, seed, fixed),
        "study_digest": _trials_digest(study),
    }


def ship(record: dict[str, Any], directory: str | Path) -> Path:
    """Write a tuned configuration to ``directory/CONTROLLER.json`` (atomically)."""
    path = Path(directory) / f"{record['controller']}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_text(path) as handle:
        handle.write(json.dumps(record, indent=2, sort_keys=True) + "\n")
    return path
