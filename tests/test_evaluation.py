"""The evaluation harness: JSONL store, resume, malformed lines, failing controllers, workers."""

import json
import multiprocessing
import os
import subprocess
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from smm_gym.evaluation import runner
from smm_gym.evaluation.results import MalformedRecordWarning, ResultStore, read_records
from smm_gym.evaluation.runner import ONE_THREAD_ENV, TIMING_FIELDS, evaluate

FAST = {"env_kwargs": {"image_size": (32, 32)}, "max_steps": 60}


def strip_timing(records):
    """Records as stored (a JSON round trip), without the machine-speed fields."""
    return [
        json.loads(json.dumps({k: v for k, v in r.items() if k not in (*TIMING_FIELDS, "meta")}))
        for r in records
    ]


def test_records_have_the_metrics_and_metadata(tmp_path):
    (record,) = evaluate(
        "pbvs", "Planar3DoF-v0", "paper-table1", episodes=1, output=tmp_path / "r.jsonl", **FAST
    )
    for key in (
        "success",
        "success_inria",
        "success_cns",
        "path_length",
        "velocity_smoothness",
        "initial_visible_fraction",
        "trajectory",
        "meta",
        "config",
    ):
        assert key in record
    assert record["meta"]["suite"] and record["meta"]["numpy"] == np.__version__
    camera = np.array(record["trajectory"]["camera"])
    assert camera.shape == (record["iterations"] + 1, 6)
    # the path is at least the straight line between the first and last camera centres
    assert record["path_length"] >= np.linalg.norm(camera[-1, :3] - camera[0, :3]) - 1e-9
    assert len(read_records(tmp_path / "r.jsonl")) == 1


def test_rerun_skips_stored_episodes(tmp_path):
    out = tmp_path / "r.jsonl"
    first = evaluate("pbvs", "Planar3DoF-v0", "paper-table1", episodes=3, output=out, **FAST)
    again = evaluate("pbvs", "Planar3DoF-v0", "paper-table1", episodes=3, output=out, **FAST)
    assert len(read_records(out)) == 3
    assert strip_timing(first) == strip_timing(again)
    more = evaluate("pbvs", "Planar3DoF-v0", "paper-table1", episodes=5, output=out, **FAST)
    assert len(more) == 5 and len(read_records(out)) == 5


def test_a_changed_default_never_reuses_stored_episodes(tmp_path, monkeypatch):
    """The store keys episodes by the built controller's configuration, defaults included."""
    import functools

    from smm_gym.controllers import registry
    from smm_gym.controllers.robustness.robust_servos import smm_robust

    out = tmp_path / "r.jsonl"
    kwargs = {"episodes": 1, "output": out, **FAST, "max_steps": 3}
    evaluate("smm-robust", "Planar3DoF-v0", "paper-table1", **kwargs)
    evaluate("smm-robust", "Planar3DoF-v0", "paper-table1", **kwargs)
    assert len(read_records(out)) == 1  # unchanged: resumed
    old = (functools.partial(smm_robust, switch_ratio=0.5), "an older default")
    monkeypatch.setitem(registry.CONTROLLERS, "smm-robust", old)
    evaluate("smm-robust", "Planar3DoF-v0", "paper-table1", **kwargs)
    first, second = read_records(out)
    assert first["config"] != second["config"]


def test_parameters_digest_reads_values_arrays_and_nested_objects():
    from smm_gym.evaluation.fingerprint import describe, parameters_digest

    class Law:
        def __init__(self, gain, kernel):
            self.gain, self.kernel, self.me = gain, kernel, self

    a, b = Law(1.0, np.arange(4.0)), Law(1.0, np.arange(4.0))
    assert parameters_digest(a) == parameters_digest(b)  # by value, not identity; cycle ends
    assert parameters_digest(Law(2.0, np.arange(4.0))) != parameters_digest(a)
    assert parameters_digest(Law(1.0, np.arange(4.0) + 1)) != parameters_digest(a)
    assert "0x" not in describe(a)


def test_malformed_lines_are_reported_and_skipped(tmp_path):
    out = tmp_path / "r.jsonl"
    evaluate("pbvs", "Planar3DoF-v0", "paper-table1", episodes=1, output=out, **FAST)
    with out.open("a") as handle:
        handle.write("not json\n")
        handle.write('{"env": "x"}\n')  # JSON but no key fields
        handle.write('{"env": "smm_gym/Planar3DoF-v0", "contr')  # a killed writer's half line
    with pytest.warns(MalformedRecordWarning) as caught:
        store = ResultStore(out)
    assert len(caught) == 3 and len(store.records) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MalformedRecordWarning)
        evaluate("pbvs", "Planar3DoF-v0", "paper-table1", episodes=2, output=out, **FAST)
        assert len(read_records(out)) == 2  # the new record starts on its own line
    assert out.read_text().count("\n") == 5  # the half line was closed, not joined


class Exploding:
    name, privileged = "exploding", False

    def __init__(self, nan: bool = False):
        self.nan, self.diagnostics = nan, {}

    def reset(self, observation, info):
        self.steps = 0

    def act(self, observation, info):
        self.steps += 1
        if self.steps > 3:
            if self.nan:
                return np.full(3, np.nan)
            raise RuntimeError("boom")
        return np.zeros(3)


@pytest.mark.parametrize(
    "nan, failure", [(False, "controller_error: RuntimeError: boom"), (True, "invalid_action")]
)
def test_a_failing_controller_fails_only_its_episode(nan, failure):
    records = evaluate(
        Exploding,
        "Planar3DoF-v0",
        "paper-table1",
        episodes=2,
        controller_kwargs={"nan": nan},
        **FAST,
    )
    assert len(records) == 2
    for r in records:
        assert r["failure"].startswith(failure) and not r["success"] and r["iterations"] == 3


class CannotStart(Exploding):
    name = "cannot-start"

    def reset(self, observation, info):
        raise ValueError("needs landmarks")


def test_a_controller_failing_at_reset_fails_only_its_episode():
    records = evaluate(CannotStart, "Planar3DoF-v0", "paper-table1", episodes=2, **FAST)
    assert [r["failure"] for r in records] == ["controller_error: ValueError: needs landmarks"] * 2
    assert all(r["iterations"] == 0 and not r["success"] for r in records)


def test_serial_and_parallel_runs_are_identical():
    serial = evaluate("photometric", "FreeCamera6DoF-Noisy-v0", "random", episodes=3, **FAST)
    parallel = evaluate(
        "photometric", "FreeCamera6DoF-Noisy-v0", "random", episodes=3, workers=2, **FAST
    )
    assert strip_timing(serial) == strip_timing(parallel)


def test_resume_after_a_killed_run(tmp_path):
    """The child reports each stored episode on its stdout; it is killed after the third
    report (an event, not a deadline), then the run resumes."""
    out = tmp_path / "killed.jsonl"
    code = (
        "from smm_gym.evaluation.runner import evaluate\n"
        f"evaluate('photometric', 'FreeCamera6DoF-v0', 'random', episodes=40, output={str(out)!r},"
        " env_kwargs={'image_size': (32, 32)}, max_steps=200,"
        " progress=lambda r: print(r['episode'], flush=True))\n"
    )
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    reported = [process.stdout.readline() for _ in range(3)]
    process.kill()
    process.wait()
    assert all(line.strip() for line in reported), reported
    written = len(read_records(out))
    assert 3 <= written < 40, "the run must be killed mid-way"
    records = evaluate(
        "photometric",
        "FreeCamera6DoF-v0",
        "random",
        episodes=40,
        output=out,
        env_kwargs={"image_size": (32, 32)},
        max_steps=200,
    )
    stored = read_records(out)
    keys = [(r["episode"], r["seed"]) for r in stored]
    assert len(stored) == 40 and len(set(keys)) == 40  # no duplicate, none missing
    assert sorted(keys) == [(i, i) for i in range(40)]
    assert [r["episode"] for r in records] == list(range(40))


def test_bad_arguments():
    with pytest.raises(ValueError, match="workers"):
        evaluate("pbvs", "Planar3DoF-v0", "paper-table1", workers=0, **FAST)
    with pytest.raises(ValueError, match="is for FreeCamera6DoF"):
        evaluate("pbvs", "Planar3DoF-v0", "visp", **FAST)


def test_workers_are_spawned_single_threaded(monkeypatch):
    """numpy and scipy read their thread counts at import: a worker must be spawned with one
    thread in its environment, and the parent's environment comes back as it was."""
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    context = multiprocessing.get_context("spawn")
    with (
        runner._spawned_single_threaded(),
        ProcessPoolExecutor(1, mp_context=context) as pool,
    ):
        seen = {name: pool.submit(os.getenv, name).result() for name in ONE_THREAD_ENV}
    assert seen == ONE_THREAD_ENV
    assert os.environ["OPENBLAS_NUM_THREADS"] == "4" and "MKL_NUM_THREADS" not in os.environ
