"""Evaluate any policy on any registered env over a scenario set, serially or in processes.

``evaluate`` expands a scenario into episode tasks, skips those already in the output file
(written by the same code: ``fingerprint.source_digest``), runs the rest (in ``workers``
processes, each building its own env and renderer) and streams one record per finished episode
to the append-only JSONL store, which several runs may share (``results.ResultStore``). Records
carry the suite and library versions, the code's digest, the git commit and the machine. An
episode's record does not depend on the episodes run before it, their order or the number of
workers (apart from timings): each episode runs on a freshly reset env with one thread per
library (BLAS, OpenCV, torch) in every process, serial or not.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import itertools
import multiprocessing
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import gymnasium
import numpy as np
import scipy
import threadpoolctl

import smm_gym
from smm_gym.controllers.registry import controller_fingerprint, make_controller, plugin_source
from smm_gym.evaluation.fingerprint import factory_fingerprint, source_digest
from smm_gym.evaluation.harness import StopRule, full_env_id, make_env, reset_info, run_episode
from smm_gym.evaluation.policy import Policy
from smm_gym.evaluation.results import ResultStore, config_digest, record_key
from smm_gym.evaluation.scenarios import EpisodeSpec, get_scenario

#: Fields of a record that depend on the machine's speed, not on the episode.
TIMING_FIELDS = ("ms_per_step", "policy_ms_per_step")


@dataclass(frozen=True)
class Task:
    """One episode to run: everything a worker process needs, picklable."""

    env_id: str
    env_kwargs: dict[str, Any]
    controller: str | Callable[[], Policy]
    controller_kwargs: dict[str, Any]
    scenario: str
    episode: int
    spec: EpisodeSpec
    max_steps: int
    config: str
    trajectories: bool = True
    stop_rule: StopRule = field(default_factory=StopRule)

    def key(self, controller_name: str) -> tuple:
        return (
            self.env_id,
            controller_name,
            self.scenario,
            self.episode,
            self.spec.seed,
            self.config,
        )


@functools.cache
def metadata() -> dict[str, Any]:
    """Versions, git commit and machine, stored with every record."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parent,
            timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return {
        "suite": smm_gym.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "opencv": cv2.__version__,
        "python": platform.python_version(),
        "source": source_digest(),
        "git_commit": commit or None,
        "machine": f"{platform.node()} {platform.machine()} {platform.processor()}".strip(),
    }


@functools.lru_cache(maxsize=8)
def _cached_env(env_id: str, kwargs_items: tuple, max_steps: int) -> gymnasium.Env:
    return make_env(env_id, max_steps, **dict(kwargs_items))


def _freeze(value: Any) -> Any:
    if isinstance(value, dict):
        return tuple(sorted((k, _freeze(v)) for k, v in value.items()))
    if isinstance(value, list | tuple):
        return tuple(_freeze(v) for v in value)
    return value


def _make_policy(task: Task) -> Policy:
    if isinstance(task.controller, str):
        return make_controller(task.controller, **task.controller_kwargs)
    return task.controller(**task.controller_kwargs)


def run_task(task: Task) -> dict[str, Any]:
    """Run one task (in this process, on one thread per library) and return its record."""
    env = _cached_env(task.env_id, _freeze(task.env_kwargs), task.max_steps)
    policy = _make_policy(task)
    with _one_thread():
        result = run_episode(
            env,
            policy,
            task.spec,
            scenario=task.scenario,
            episode=task.episode,
            stop_rule=task.stop_rule,
            record_trajectory=task.trajectories,
        )
    record = result.to_dict()
    record.update(
        env=task.env_id,
        config=task.config,
        env_kwargs=task.env_kwargs,
        controller_kwargs=task.controller_kwargs,
        max_steps=task.max_steps,
        meta=metadata(),
    )
    source = plugin_source(task.controller) if isinstance(task.controller, str) else None
    if source is not None:  # a plug-in is named as the user named it, with its origin
        record.update(controller=task.controller, plugin=source)
    return record


def check_fits(task: Task) -> None:
    """The policy's own one-line ValueError if its ``fits(observation, info)`` refuses the
    task's env at its start (a model trained on other twist axes or image channels), before
    any episode runs; a policy without ``fits``, or a start the env refuses, is left to the
    episodes."""
    policy = _make_policy(task)
    if not hasattr(policy, "fits"):
        return
    env = _cached_env(task.env_id, _freeze(task.env_kwargs), task.max_steps)
    try:
        observation, info = env.reset(
            seed=task.spec.seed, options=task.spec.reset_options(env.unwrapped.default_desired_pose)
        )
    except ValueError:
        return
    try:
        policy.fits(observation, reset_info(env, info))
    except ValueError as exc:
        raise ValueError(f"{task.controller} cannot run on {task.env_id}: {exc}") from None


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """One thread for BLAS and OpenMP (``threadpoolctl``), OpenCV and torch while open, as in
    the workers (``ONE_THREAD_ENV``): a parallel reduction sums in another order, and a
    marginal episode then ends elsewhere with 1 and with 2 workers."""
    torch = sys.modules.get("torch")
    saved = cv2.getNumThreads(), torch.get_num_threads() if torch else None
    cv2.setNumThreads(1)
    if torch:
        torch.set_num_threads(1)
    try:
        with threadpoolctl.threadpool_limits(limits=1):
            yield
    finally:
        cv2.setNumThreads(saved[0])
        if torch and saved[1] is not None:
            torch.set_num_threads(saved[1])


def tasks_for(
    controller: str | Callable[[], Policy],
    env_id: str,
    scenario: str,
    *,
    episodes: int | None = None,
    seed: int = 0,
    max_steps: int = 800,
    env_kwargs: dict[str, Any] | None = None,
    controller_kwargs: dict[str, Any] | None = None,
    trajectories: bool = True,
) -> list[Task]:
    """The episode tasks of one (controller, env, scenario) cell."""
    env_id = full_env_id(env_id)
    spec = get_scenario(scenario)
    spec.check_env(env_id)
    env_kwargs = {**spec.env_kwargs, **(env_kwargs or {})}
    controller_kwargs = dict(controller_kwargs or {})
    # the built controller (and a learned one's model file): a changed default or a retrained
    # model never reuses stored episodes
    built = (
        controller_fingerprint(controller, **controller_kwargs)
        if isinstance(controller, str)
        else factory_fingerprint(controller, **controller_kwargs)
    )
    config = config_digest(
        env_kwargs=env_kwargs,
        controller_kwargs=controller_kwargs,
        max_steps=max_steps,
        scenario_version=spec.version,
        suite=smm_gym.__version__,
        controller=built,
    )
    return [
        Task(
            env_id,
            env_kwargs,
            controller,
            controller_kwargs,
            scenario,
            index,
            episode,
            max_steps,
            config,
            trajectories,
        )
        for index, episode in enumerate(spec.episodes(seed, episodes))
    ]


def run_tasks(
    tasks: list[Task],
    *,
    output: str | Path | None = None,
    workers: int = 1,
    progress: Callable[[dict[str, Any]], None] | None = None,
    ray_address: str | None = None,
    pool: ProcessPoolExecutor | None = None,
) -> list[dict[str, Any]]:
    """Run tasks not already stored in ``output`` by this code; return every task's record in
    task order.

    Records of the same episodes written by other code (another ``source_digest``) are not
    reused: they are counted on stderr and the episodes run again. Other runs may share
    ``output``: each claims an episode before running it and waits for the episodes others
    claimed (``results.ResultStore``). ``workers`` > 1 runs them in local processes;
    ``ray_address`` on a Ray cluster instead (``"local"`` starts a local Ray instance; needs
    the ``ray`` extra); ``pool`` (``worker_pool``) in its processes instead of new ones."""
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if ray_address is not None and importlib.util.find_spec("ray") is None:
        raise ValueError("running on Ray needs the ray extra: pip install 'smm-gym[ray]'")
    names = _record_names(tasks)
    keys = {id(t): t.key(names[id(t)]) for t in tasks}

    def execute(todo: Iterable[Task]) -> Iterator[dict[str, Any]]:
        if ray_address is None:
            return _execute(todo, workers, pool)
        return _execute_ray(list(todo), ray_address)

    if output is None:
        records = {}
        for record in execute(tasks):
            records[record_key(record)] = record
            if progress is not None:
                progress(record)
        return [records[keys[id(t)]] for t in tasks]
    store = ResultStore(output, accept=_current)
    stale = {record_key(r) for r in store.records if not _current(r)} & set(keys.values())
    stale = {k for k in stale if k not in store}
    if stale:
        print(
            f"{output}: {len(stale)} stored episodes were written by other code than this "
            f"({source_digest()}): running them again",
            file=sys.stderr,
        )
    pending = [t for t in tasks if keys[id(t)] not in store]
    fresh: dict[tuple, dict[str, Any]] = {}  # this run's records, whatever code a worker ran
    while pending:
        waiting: list[Task] = []

        def claimed(batch: list[Task] = pending, waiting: list[Task] = waiting) -> Iterator[Task]:
            for task in batch:
                if store.claim(keys[id(task)]):
                    yield task
                elif keys[id(task)] not in store:  # another writer runs it
                    waiting.append(task)

        for record in execute(claimed()):
            store.append(record)
            store.release(record_key(record))
            fresh[record_key(record)] = record
            if progress is not None:
                progress(record)
        pending = _await_others(store, waiting, keys, progress)
    return [fresh.get(keys[id(t)]) or store.get(keys[id(t)]) for t in tasks]


def _current(record: dict[str, Any]) -> bool:
    """Whether a stored record was written by this code."""
    return record.get("meta", {}).get("source") == source_digest()


def _await_others(
    store: ResultStore,
    waiting: list[Task],
    keys: dict[int, tuple],
    progress: Callable[[dict[str, Any]], None] | None,
) -> list[Task]:
    """Wait until the episodes other writers claimed are stored; return those whose writer
    died (or gave them up) before storing them, for this run to take over."""
    while waiting:
        store.refresh()
        for task in [t for t in waiting if keys[id(t)] in store]:
            waiting.remove(task)
            if progress is not None:
                progress(store.get(keys[id(task)]))
        orphans = [t for t in waiting if store.claim(keys[id(t)])]
        if orphans:
            return orphans
        if waiting:
            time.sleep(POLL_SECONDS)
    return []


#: How often a run waiting for another writer's episodes reads the store again (s).
POLL_SECONDS = 0.2


def _record_names(tasks: list[Task]) -> dict[int, str]:
    """The controller name each task's record carries, by ``id(task)`` (an alias resolves to
    its policy's name; a plug-in keeps its spec). Builds each controller once: a bad one fails
    here, before any episode."""
    built: dict[tuple, str] = {}
    names = {}
    for t in tasks:
        ident = (
            t.controller if isinstance(t.controller, str) else id(t.controller),
            _freeze(t.controller_kwargs),
        )
        if ident not in built:
            name = _make_policy(t).name
            plugin = isinstance(t.controller, str) and plugin_source(t.controller) is not None
            built[ident] = t.controller if plugin else name
        names[id(t)] = built[ident]
    return names


def stored_records(
    tasks: list[Task], records: list[dict[str, Any]]
) -> tuple[list[dict[str, Any]], int]:
    """The stored records of ``tasks`` (in task order) among ``records``, and how many tasks
    have none: a store may hold other suites' episodes and earlier versions' (whose ``config``
    differs), which a rebuild of one suite must leave out."""
    names = _record_names(tasks)
    by_key = {record_key(r): r for r in sorted(records, key=_current)}  # this code's last
    found = [by_key.get(t.key(names[id(t)])) for t in tasks]
    return [r for r in found if r is not None], sum(r is None for r in found)


#: Environment that makes OpenBLAS, MKL and OpenMP run one thread in a process that loads them
#: with it: numpy and scipy read it once, at import, so a worker must be spawned with it.
ONE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


@contextlib.contextmanager
def _spawned_single_threaded() -> Iterator[None]:
    """While open, processes spawned from this one compute on one thread (``ONE_THREAD_ENV``);
    this process's environment is restored on exit. With one BLAS thread per core in every
    worker, two workers on 2 cores ran a learned controller 4 times slower and the refined
    illumination field 9 times slower (a 368-unknown solve: 44 ms instead of 0.6 ms, the
    threads of each worker waiting on the other's)."""
    saved = {name: os.environ.get(name) for name in ONE_THREAD_ENV}
    os.environ.update(ONE_THREAD_ENV)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _one_thread_per_worker() -> None:
    """The libraries that can be set after import, in each worker: OpenCV and torch."""
    cv2.setNumThreads(1)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


@contextlib.contextmanager
def worker_pool(workers: int) -> Iterator[ProcessPoolExecutor | None]:
    """Local worker processes kept open for several ``run_tasks(..., pool=)`` calls: a tuning
    study spawns its workers once, not once a trial, and their per-process caches (PCA bases)
    last. ``None`` for one worker (episodes then run in this process)."""
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if workers == 1:
        yield None
        return
    context = multiprocessing.get_context("spawn")
    with (
        _spawned_single_threaded(),
        ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=_one_thread_per_worker
        ) as pool,
    ):
        yield pool


def _execute(
    tasks: Iterable[Task], workers: int, pool: ProcessPoolExecutor | None = None
) -> Iterator[dict[str, Any]]:
    """Records of ``tasks``, drawn one at a time as one of ``workers`` frees up (an episode is
    claimed only when it starts), in the order they finish; in ``pool``'s processes where
    given (``workers`` of them)."""
    tasks = iter(tasks)
    if pool is None and workers == 1:
        for task in tasks:
            yield run_task(task)
        return
    if pool is None:
        with worker_pool(workers) as pool:
            yield from _execute(tasks, workers, pool)
        return
    running = {pool.submit(run_task, task) for task in itertools.islice(tasks, workers)}
    while running:
        done, running = wait(running, return_when=FIRST_COMPLETED)
        for future in done:
            yield future.result()
            running.update(pool.submit(run_task, t) for t in itertools.islice(tasks, 1))


def _execute_ray(tasks: list[Task], address: str) -> Iterator[dict[str, Any]]:
    import ray

    if not ray.is_initialized():
        ray.init(
            address=None if address == "local" else address,
            include_dashboard=False,
            log_to_driver=False,
            ignore_reinit_error=True,
        )
    remote = ray.remote(run_task)
    pending = [remote.remote(task) for task in tasks]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        yield ray.get(done[0])


def evaluate(
    controller: str | Callable[[], Policy],
    env_id: str,
    scenario: str,
    *,
    output: str | Path | None = None,
    workers: int = 1,
    progress: Callable[[dict[str, Any]], None] | None = None,
    ray_address: str | None = None,
    **options: Any,
) -> list[dict[str, Any]]:
    """Evaluate a controller (registry name, or a picklable factory of a Policy) on an env over
    a scenario set; ``options`` go to ``tasks_for`` (episodes, seed, max_steps, env_kwargs,
    controller_kwargs, trajectories). A controller that cannot run on the env is refused
    before the first episode (``check_fits``)."""
    tasks = tasks_for(controller, env_id, scenario, **options)
    if tasks:
        check_fits(tasks[0])
    return run_tasks(
        tasks,
        output=output,
        workers=workers,
        progress=progress,
        ray_address=ray_address,
    )
