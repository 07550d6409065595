"""Controller names: the methods, the presets, and the names of 0.3.1, whose records
and digests stay valid."""

import json
import warnings
from pathlib import Path

import pytest

from smm_gym.controllers.names import RENAMED, current_name, earlier_name
from smm_gym.controllers.registry import (
    CONTROLLERS,
    FAMILIES,
    PRESETS,
    controller_fingerprint,
    make_controller,
)
from smm_gym.evaluation.results import read_records

#: the digests of every built-in name, taken at 0.3.1 under its name of then
PINNED = json.loads((Path(__file__).parent / "data" / "controller_digests.json").read_text())


@pytest.mark.parametrize("earlier", sorted(PINNED))
def test_every_controller_keeps_its_digest_under_its_current_name(earlier):
    """A stored episode matches its controller after the renames and the folder moves; a
    changed default fails here (re-pin with tests/data/controller_digests.json if intended)."""
    name = current_name(earlier)
    assert controller_fingerprint(name) == PINNED[earlier], name


def test_renames_round_trip_and_leave_other_names_alone():
    for old, new in RENAMED.items():
        assert current_name(old) == new
        if old != "gmm":
            assert earlier_name(new) == old
    assert current_name("smm-h1/depth-map") == "smm@h1/depth-map"
    for name in ("smm", "smm-robust", "smm-residual", "smm@tuned", "sb3:runs/a/b.zip"):
        assert current_name(name) == name and earlier_name(name) == name


def test_methods_are_few_and_each_has_a_family():
    assert 11 <= len(CONTROLLERS) <= 22
    assert not [name for name in CONTROLLERS if "@" in name]
    assert set(FAMILIES) == set(CONTROLLERS)
    assert set(FAMILIES.values()) <= {"direct", "geometric", "oracle", "learned", "plug-in"}


def test_presets_build_under_their_address():
    for preset in ("h1", "paper", "fast", "lm-mean"):
        assert make_controller(f"smm@{preset}").name == f"smm@{preset}"
    assert make_controller("smm-h1").name == "smm@h1"  # an earlier name builds today's
    assert make_controller("gmm").name == "pgm"
    assert len(PRESETS["smm"]) >= 25


def test_unknown_names_list_the_methods_and_point_to_the_presets():
    with pytest.raises(ValueError, match="expected one of smm, pgm, ") as error:
        make_controller("smn")
    assert "--presets" in str(error.value) and "smm@h1" not in str(error.value)
    with pytest.raises(ValueError, match=r"unknown setting or preset 'h3' in 'smm@h3'.*--presets"):
        make_controller("smm@h3")


def test_records_of_earlier_names_load_under_todays(tmp_path):
    path = tmp_path / "old.jsonl"
    fields = {"env": "e", "scenario": "s", "episode": 0, "seed": 1, "config": "c"}
    path.write_text(
        "\n".join(json.dumps({**fields, "controller": n}) for n in ("smm-h1", "gmm", "pgm"))
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        names = [r["controller"] for r in read_records(path)]
    assert names == ["smm@h1", "pgm", "pgm"]
