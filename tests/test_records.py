"""Records you can trust: keys by content, outcomes independent of order and workers, one store
shared by several writers."""

import functools
import json
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

from smm_gym.evaluation import runner
from smm_gym.evaluation.fingerprint import source_digest
from smm_gym.evaluation.results import (
    MalformedRecordWarning,
    ResultStore,
    canonical,
    config_digest,
    read_records,
)
from smm_gym.evaluation.runner import TIMING_FIELDS, evaluate, tasks_for

FAST = {"env_kwargs": {"image_size": (32, 32)}, "max_steps": 60}


def comparable(record):
    """A record as stored, without what depends on the machine or the run."""
    plain = json.loads(json.dumps(record))
    return {k: v for k, v in plain.items() if k not in (*TIMING_FIELDS, "meta")}


# ---------------------------------------------------------------------------- keys by content


def test_arrays_that_differ_in_a_block_have_different_digests():
    """numpy's repr of a 512x512 array is truncated: the digest must read the bytes."""
    a = np.zeros((512, 512), np.uint8)
    b = a.copy()
    b[200:300, 200:300] = 255
    assert repr(a) == repr(b)
    assert config_digest(texture=a) != config_digest(texture=b)
    assert config_digest(texture=a) == config_digest(texture=a.copy())
    assert config_digest(texture=a) != config_digest(texture=a.astype(np.uint16))
    assert config_digest(texture=a) != config_digest(texture=a.reshape(256, 1024))


def test_a_texture_file_edited_in_place_is_a_new_configuration(tmp_path):
    import cv2

    path = tmp_path / "scene.png"
    cv2.imwrite(str(path), np.full((64, 64), 100, np.uint8))
    kwargs = {"texture": str(path), "image_size": (32, 32)}
    before = tasks_for("pbvs", "Planar3DoF-v0", "paper-table1", env_kwargs=kwargs)[0].config
    assert canonical(str(path))["__file__"][0] == str(path)  # the path kept for display
    cv2.imwrite(str(path), np.full((64, 64), 101, np.uint8))
    after = tasks_for("pbvs", "Planar3DoF-v0", "paper-table1", env_kwargs=kwargs)[0].config
    assert before != after


def test_an_edited_texture_file_is_not_served_its_old_episodes(tmp_path):
    import cv2

    path, out = tmp_path / "scene.png", tmp_path / "r.jsonl"
    texture = np.random.default_rng(0).integers(0, 255, (128, 128), dtype=np.uint8)
    cv2.imwrite(str(path), cv2.GaussianBlur(texture, (0, 0), 3))
    options = {**FAST, "env_kwargs": {"image_size": (32, 32), "texture": str(path)}}
    evaluate("pbvs", "Planar3DoF-v0", "paper-table1", episodes=1, output=out, **options)
    cv2.imwrite(str(path), 255 - texture)
    evaluate("pbvs", "Planar3DoF-v0", "paper-table1", episodes=1, output=out, **options)
    first, second = read_records(out)
    assert first["config"] != second["config"]


def legacy_digest(**arguments):
    """smm-gym 0.3.1's digest, for arguments that are plain JSON."""
    import hashlib

    text = json.dumps(arguments, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


@pytest.mark.parametrize("suite", ["paper", "occlusion", "lighting", "robustness"])
def test_every_suite_configuration_keeps_its_digest(suite):
    """Plain-JSON configurations (every task of every suite) keep 0.3.1's digest, so stored
    records of today's boards still match their tasks."""
    from smm_gym.evaluation.leaderboard import suite_tasks

    seen = set()
    for task in suite_tasks(suite):
        if task.config in seen:
            continue
        seen.add(task.config)
        spec = runner.get_scenario(task.scenario)
        controller = runner.controller_fingerprint(task.controller, **task.controller_kwargs)
        arguments = {
            "env_kwargs": task.env_kwargs,
            "controller_kwargs": task.controller_kwargs,
            "max_steps": task.max_steps,
            "scenario_version": spec.version,
            "suite": runner.smm_gym.__version__,
            "controller": controller,
        }
        assert task.config == legacy_digest(**arguments), (task.controller, task.scenario)
    assert seen


def test_stored_records_of_an_earlier_commit_still_load(tmp_path):
    """A store written by 0.3.1 (records without the source digest) builds its board; its
    episodes are run again rather than reused."""
    from smm_gym.evaluation.leaderboard import build

    out = tmp_path / "old.jsonl"
    records = evaluate("pbvs", "Planar3DoF-v0", "paper-table1", episodes=2, output=out, **FAST)
    old = [{**r, "meta": {k: v for k, v in r["meta"].items() if k != "source"}} for r in records]
    out.write_text("".join(json.dumps(r) + "\n" for r in old))
    written = build(read_records(out), tmp_path / "board")
    board = written["markdown"].read_text()
    assert "Planar3DoF-v0, paper-table1 (2 episodes)" in board and "| pbvs (oracle) |" in board
    rerun = evaluate("pbvs", "Planar3DoF-v0", "paper-table1", episodes=2, output=out, **FAST)
    assert [r["meta"]["source"] for r in rerun] == [source_digest()] * 2
    assert len(read_records(out)) == 4
    assert [comparable(r) for r in rerun] == [comparable(r) for r in old]


class Scaled:
    """A plug-in policy built by a callable, not a registry name."""

    name, privileged = "scaled", False

    def __init__(self, gain=1.0):
        self.gain, self.diagnostics = gain, {}

    def reset(self, observation, info):
        pass

    def act(self, observation, info):
        return np.zeros(3)


def test_a_callable_controller_is_keyed_by_its_parameters():
    configs = {
        tasks_for(factory, "Planar3DoF-v0", "paper-table1", controller_kwargs=kw)[0].config
        for factory, kw in (
            (Scaled, {}),
            (Scaled, {"gain": 2.0}),
            (functools.partial(Scaled, gain=3.0), {}),
            (lambda: Scaled(4.0), {}),
        )
    }
    assert len(configs) == 4
    same = tasks_for(Scaled, "Planar3DoF-v0", "paper-table1", controller_kwargs={"gain": 2.0})
    again = tasks_for(Scaled, "Planar3DoF-v0", "paper-table1", controller_kwargs={"gain": 2.0})
    assert same[0].config == again[0].config


def test_source_digest_ignores_documentation_and_sees_code():
    from smm_gym.evaluation import fingerprint

    tree = fingerprint.ast.parse('"""doc"""\ndef f(x):\n    """doc"""\n    return x + 1\n')
    edited = fingerprint.ast.parse('"""other"""\ndef f(x):  # note\n    return x + 1\n')
    changed = fingerprint.ast.parse('"""doc"""\ndef f(x):\n    return x + 2\n')
    dump = [fingerprint.ast.dump(fingerprint._without_docstrings(t)) for t in (tree, edited)]
    assert dump[0] == dump[1]
    assert fingerprint.ast.dump(fingerprint._without_docstrings(changed)) != dump[0]
    assert len(source_digest()) == 12 and source_digest() == source_digest()


# ---------------------------------------------------------------------------- reproducibility


def run_cell(tasks, workers=1, output=None, pool=None):
    return {
        (r["controller"], r["episode"]): comparable(r)
        for r in runner.run_tasks(tasks, workers=workers, output=output, pool=pool)
    }


def cell_tasks():
    """Cells whose controllers keep state between episodes in a process: pca's basis cache,
    the homography's OpenCV registration, the photometric servo's BLAS solves."""
    tasks = []
    for controller, kwargs in (
        ("pca", {"samples": 120, "components": 8}),
        ("homography", {}),
        ("photometric", {}),
    ):
        tasks += tasks_for(
            controller,
            "FreeCamera6DoF-v0",
            "paper-table2",
            episodes=3,
            max_steps=40,
            env_kwargs={"image_size": (40, 40)},
            controller_kwargs=kwargs,
            trajectories=True,
        )
    return tasks


def test_an_episode_does_not_depend_on_order_or_workers():
    tasks = cell_tasks()
    forward = run_cell(tasks)
    backward = run_cell(tasks[::-1])
    parallel = run_cell(tasks, workers=2)
    assert forward == backward
    assert forward == parallel
    assert len(forward) == 9
    with runner.worker_pool(2) as pool:  # workers kept across calls, caches warm
        kept = [run_cell(tasks[::-1], workers=2, pool=pool) for _ in range(2)]
    assert kept == [forward, forward]


def test_ur5_views_around_the_goal_do_not_depend_on_the_occluder():
    """pca learns from render_view: on the occluded arm it must render the clean scene."""
    import gymnasium as gym

    clean = gym.make("smm_gym/UR5Tabletop-v0").unwrapped
    occluded = gym.make("smm_gym/UR5Tabletop-Occluded-v0").unwrapped
    clean.reset(seed=0)
    occluded.reset(seed=0)
    for _ in range(40):  # the cube slides into the view from step 10
        observation, *_ = occluded.step(np.zeros(6))
    here = occluded.camera_pose
    assert np.mean(observation["image"] != occluded.render_view(here)) > 0.01  # the cube
    pose = occluded.desired_pose
    pose[:3, 3] += pose[:3, :3] @ np.array([0.01, 0.0, 0.0])
    np.testing.assert_array_equal(occluded.render_view(pose), clean.render_view(pose))
    np.testing.assert_array_equal(occluded.render_view(here), clean.render_view(here))


# ---------------------------------------------------------------------------- several writers

WRITER = """
import sys
from smm_gym.evaluation.runner import evaluate
records = evaluate('photometric', 'FreeCamera6DoF-v0', 'random', episodes=12, output=sys.argv[1],
                   env_kwargs={'image_size': (32, 32)}, max_steps=60, trajectories=False)
print(len(records), sorted({r['episode'] for r in records}) == list(range(12)))
"""


def test_two_processes_share_one_store(tmp_path):
    out = tmp_path / "shared.jsonl"
    writers = [
        subprocess.Popen(
            [sys.executable, "-c", WRITER, str(out)], stdout=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    outputs = [w.communicate()[0].split() for w in writers]
    assert all(w.returncode == 0 for w in writers)
    assert outputs == [["12", "True"], ["12", "True"]]  # each returns every episode
    stored = read_records(out)
    assert sorted(r["episode"] for r in stored) == list(range(12))  # each written once
    assert {r["meta"]["source"] for r in stored} == {source_digest()}
    assert not list((tmp_path / "shared.jsonl.claims").glob("*.json"))  # claims released


def test_a_dead_writers_claim_is_taken_over(tmp_path):
    out = tmp_path / "r.jsonl"
    (task,) = tasks_for("pbvs", "Planar3DoF-v0", "paper-table1", episodes=1, **FAST)
    key = task.key("pbvs")
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        text=True,
        capture_output=True,
        check=True,
    )
    store = ResultStore(out)
    path = store._claim_path(key)
    path.parent.mkdir()
    from smm_gym.evaluation import results

    path.write_text(json.dumps({"host": results._OWNER["host"], "pid": int(dead.stdout)}))
    assert store.claim(key)  # its process has ended
    path.write_text(json.dumps({"host": "elsewhere", "pid": 1}))
    assert not store.claim(key)  # another host's claim is taken to be alive
    path.unlink()
    (record,) = runner.run_tasks([task], output=out)
    assert read_records(out) == [json.loads(json.dumps(record))] and not path.exists()


# ---------------------------------------------------------------------------- bad lines


@pytest.mark.parametrize(
    "line, reason",
    [
        ("[1, 2]", "a JSON list, not an object"),
        ("3", "a JSON int, not an object"),
        ('"text"', "a JSON str, not an object"),
        ("null", "a JSON NoneType, not an object"),
        ('{"env": "x"}', "KeyError"),
        (
            '{"env": ["x"], "controller": "c", "scenario": "s", "episode": 0, "seed": 0, '
            '"config": "c"}',
            "env is",
        ),
    ],
)
def test_non_object_lines_are_reported_like_malformed_ones(tmp_path, line, reason):
    out = tmp_path / "r.jsonl"
    evaluate("pbvs", "Planar3DoF-v0", "paper-table1", episodes=1, output=out, **FAST)
    with out.open("a") as handle:
        handle.write(line + "\n")
    with pytest.warns(MalformedRecordWarning, match=f"r.jsonl:2: .*{reason}"):
        assert len(read_records(out)) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MalformedRecordWarning)
        again = evaluate("pbvs", "Planar3DoF-v0", "paper-table1", episodes=1, output=out, **FAST)
        assert len(again) == 1 and len(read_records(out)) == 1  # reused, not run again


# ---------------------------------------------------------------------------- the store itself


def test_canonical_keeps_plain_json_and_names_what_it_hashes(tmp_path):
    plain = {"a": None, "b": True, "c": 3, "d": 2.5, "e": "camera", "f": [1, (2, 3)]}
    assert canonical(plain) == {**plain, "f": [1, [2, 3]]}
    assert canonical(np.float32(0.5)) == 0.5 and canonical(np.int64(3)) == 3
    assert canonical("a\0b") == "a\0b"  # no path can hold a NUL byte
    assert canonical(Scaled(2.0))["__object__"].endswith("Scaled({'diagnostics': {}, 'gain': 2.0})")
    digest = config_digest(x=1)
    assert len(digest) == 12 and int(digest, 16) >= 0
    big = tmp_path / "big.bin"
    big.write_bytes(bytes(range(256)) * 8193)  # more than one 1 MiB block
    import hashlib

    assert canonical(big)["__file__"] == [str(big), hashlib.sha256(big.read_bytes()).hexdigest()]


def test_a_store_sees_what_another_writer_appended(tmp_path):
    out = tmp_path / "deep" / "er" / "r.jsonl"  # missing folders are made
    ours, theirs = ResultStore(out), ResultStore(out)
    records = [
        {"env": "e", "controller": "c", "scenario": "s", "episode": i, "seed": i, "config": "x"}
        for i in range(3)
    ]
    theirs.append(records[0])
    assert ours.refresh() == [records[0]] and ours.refresh() == []
    theirs.extend(records[1:])
    assert ours.refresh() == records[1:] and len(ours.records) == 3
    assert ours.get(("e", "c", "s", 2, 2, "x")) == records[2]
    with out.open("a") as handle:
        handle.write("{broken\n")
    with pytest.warns(MalformedRecordWarning, match=r"r\.jsonl:4: ") as caught:
        ours.refresh()  # numbered from the file's start, not from the last read
    assert caught[0].filename == __file__  # reported where the store is used
    assert out.read_bytes().count(b"\n") == 4  # one line per record, no blank line added
    with pytest.warns(MalformedRecordWarning) as caught:
        read_records(out)
    assert caught[0].filename == __file__


def test_a_claim_is_refused_only_while_its_process_lives(tmp_path, monkeypatch):
    from smm_gym.evaluation import results

    store = ResultStore(tmp_path / "r.jsonl")
    key = ("e", "c", "s", 0, 0, "x")
    path = store._claim_path(key)
    path.parent.mkdir()
    here = results._OWNER["host"]
    path.write_text(json.dumps({"host": here + "-zz", "pid": 2**22 + 7}))
    assert not store.claim(key)  # another host: taken to be alive, whatever its pid
    path.write_text("not json")
    assert store.claim(key)  # an unreadable claim is nobody's
    assert json.loads(path.read_text())["pid"] == results._OWNER["pid"]
    assert store.claim(key)  # already ours
    path.write_text(json.dumps({"host": here, "pid": 1}))

    def refused(pid, signal):
        raise PermissionError("another user's process")

    monkeypatch.setattr(results.os, "kill", refused)
    assert not store.claim(key)  # alive, though not ours to signal
    store.release(key)
    assert path.exists()  # not ours to release


def test_digests_ignore_argument_order_and_odd_names():
    assert config_digest(a=1, b={"x": 1, "y": 2}) == config_digest(b={"y": 2, "x": 1}, a=1)
    long_name = "x" * 5000  # too long for a path: OSError from the file system, kept as text
    assert canonical(long_name) == long_name


def test_the_store_keeps_numpy_values_nan_and_reads_past_blank_lines(tmp_path):
    out = tmp_path / "r.jsonl"
    store = ResultStore(out)
    base = {"env": "e", "controller": "c", "scenario": "s", "seed": 0, "config": "x"}
    store.append({**base, "episode": 0, "error": np.float64(0.5), "pose": np.arange(3.0)})
    store.append({**base, "episode": 1, "error": float("nan")})
    with out.open("a") as handle:
        handle.write("\n\n")
    ResultStore(out).append({**base, "episode": 2})
    first, second, third = read_records(out)
    assert first["error"] == 0.5 and first["pose"] == [0.0, 1.0, 2.0]
    assert math.isnan(second["error"]) and third["episode"] == 2


def test_a_live_writers_claim_is_kept_and_its_process_left_alone(tmp_path):
    from smm_gym.evaluation import results

    store = ResultStore(tmp_path / "r.jsonl")
    key = ("e", "c", "s", 0, 0, "x")
    path = store._claim_path(key)
    path.parent.mkdir()
    writer = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    try:
        path.write_text(json.dumps({"host": results._OWNER["host"], "pid": writer.pid}))
        assert not store.claim(key)
        with pytest.raises(subprocess.TimeoutExpired):  # only asked whether it lives: no
            writer.wait(timeout=0.5)  # signal sent (a SIGHUP would end it at once)
        for host in ("0-first", "~last"):  # other hosts, before and after this one's name
            path.write_text(json.dumps({"host": host, "pid": 2**22 + 7}))
            assert not store.claim(key)
        for unreadable in ('{"pid": 1}', "[1]"):  # no host, not an object: nobody's
            path.write_text(unreadable)
            assert store.claim(key)
        path.unlink()
        path.mkdir()  # unreadable as a file
        assert results._read_owner(path) is None
    finally:
        writer.kill()
        writer.wait()


def test_a_stored_episode_cannot_be_claimed_and_a_one_byte_half_line_is_closed(tmp_path):
    out = tmp_path / "r.jsonl"
    out.write_bytes(b"x")  # a killed writer's first byte
    with pytest.warns(MalformedRecordWarning):
        store = ResultStore(out)
    record = {"env": "e", "controller": "c", "scenario": "s", "episode": 0, "seed": 0}
    store.append({**record, "config": "x"})
    assert out.read_bytes().startswith(b"x\n{")
    assert not store.claim(("e", "c", "s", 0, 0, "x"))  # stored: nothing left to run
