"""Episodes on a local Ray instance give the records of a serial run."""

import json

import pytest

from smm_gym.evaluation import runner
from smm_gym.evaluation.runner import TIMING_FIELDS, evaluate

ray = pytest.importorskip("ray")


def comparable(records):
    return [
        json.loads(json.dumps({k: v for k, v in r.items() if k not in (*TIMING_FIELDS, "meta")}))
        for r in records
    ]


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_matches_serial(local_ray, tmp_path, monkeypatch):
    options = {"episodes": 3, "env_kwargs": {"image_size": (32, 32)}, "max_steps": 60}
    serial = evaluate("photometric", "FreeCamera6DoF-Noisy-v0", "random", **options)

    def no_local_run(*args):
        raise AssertionError("the Ray run must not execute episodes in this process")

    monkeypatch.setattr(runner, "_execute", no_local_run)
    remote = evaluate(
        "photometric",
        "FreeCamera6DoF-Noisy-v0",
        "random",
        ray_address="local",
        output=tmp_path / "ray.jsonl",
        **options,
    )
    assert comparable(serial) == comparable(remote)
