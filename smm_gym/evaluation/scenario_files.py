"""Scenarios from a TOML or JSON file: a user's own starts, in the units of the built-in sets.

```toml
name = "my-starts"                  # default: the file's stem
description = "three starts near the goal"
families = ["FreeCamera6DoF"]       # env families it fits (default: Planar3DoF, FreeCamera6DoF)
env_kwargs = { image_size = [100, 100] }   # optional env arguments it fixes

[[episodes]]                        # a start offset in the desired camera frame
offset = { translation = [0.1, 0.0, 0.0], rotation_deg = [0.0, 0.0, 10.0] }
label = "10 cm right, 10 deg roll"

[[episodes]]                        # or absolute camera poses wTc in the world
start = { translation = [0.0, 0.0, -1.2], rotation_deg = [5.0, 0.0, 0.0] }
desired = { translation = [0.0, 0.0, -1.0], rotation_deg = [0.0, 0.0, 0.0] }
```

Translations are in m, rotations theta-u vectors in deg (``info["pose_error"]``'s convention);
the offsets run first, then the absolute episodes, each in the file's order.
The scenario's name is the path as given, so records say where their starts came from, and
its version is the digest of the file's content (an edited file never reuses stored episodes).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from smm_gym.geometry import Pose, make_pose

SUFFIXES = (".toml", ".json")
DEFAULT_FAMILIES = ("Planar3DoF", "FreeCamera6DoF")


def is_scenario_file(name: str) -> bool:
    """Whether a scenario name is a file path (a ``.toml`` or ``.json`` suffix)."""
    return Path(name).suffix.lower() in SUFFIXES


def load_scenario_file(path: str):
    """The ``Scenario`` of a file (module doc); a ValueError naming the file, the episode and
    the bad value otherwise."""
    from smm_gym.evaluation.scenarios import Scenario

    file = Path(path)
    if not file.is_file():
        raise ValueError(f"scenario file {path!r} does not exist")
    raw = file.read_bytes()
    try:
        data = tomllib.loads(raw.decode()) if file.suffix.lower() == ".toml" else json.loads(raw)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"scenario file {path!r} is not valid {file.suffix[1:]}: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(
            f"scenario file {path!r}: expected a table of keys, got {type(data).__name__}"
        )
    known = {"name", "description", "families", "env_kwargs", "episodes"}
    unknown = set(data) - known
    if unknown:
        raise ValueError(
            f"scenario file {path!r}: unknown keys {sorted(unknown)}, expected {sorted(known)}"
        )
    episodes = data.get("episodes")
    if not isinstance(episodes, list) or not episodes:
        raise ValueError(f"scenario file {path!r}: expected a non-empty list 'episodes'")
    offsets, absolute, labels, absolute_labels = [], [], [], []
    for i, episode in enumerate(episodes):
        where = f"scenario file {path!r}, episode {i}"
        if not isinstance(episode, dict):
            raise ValueError(f"{where}: expected a table, got {episode!r}")
        keys = set(episode) - {"label"}
        label = str(episode.get("label", f"episode {i + 1}"))
        if keys == {"offset"}:
            offsets.append(_pose(episode["offset"], f"{where}, offset"))
            labels.append(label)
        elif keys == {"start", "desired"}:
            absolute.append(
                (
                    _pose(episode["start"], f"{where}, start"),
                    _pose(episode["desired"], f"{where}, desired"),
                )
            )
            absolute_labels.append(label)
        else:
            raise ValueError(
                f"{where}: expected 'offset' or both 'start' and 'desired' (and an optional "
                f"'label'), got {sorted(episode)}"
            )
    families = data.get("families", DEFAULT_FAMILIES)
    if not (
        isinstance(families, list | tuple)
        and families
        and all(isinstance(f, str) for f in families)
    ):
        raise ValueError(
            f"scenario file {path!r}: families must be a list of env family names, got {families!r}"
        )
    env_kwargs = data.get("env_kwargs", {})
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"scenario file {path!r}: env_kwargs must be a table, got {env_kwargs!r}")
    return Scenario(
        name=path,
        version=int(hashlib.sha256(raw).hexdigest()[:8], 16),
        description=f"{data.get('name', file.stem)}: {data.get('description', file.name)}",
        families=tuple(families),
        offsets=tuple(offsets),
        absolute=tuple(absolute),
        env_kwargs={k: tuple(v) if isinstance(v, list) else v for k, v in env_kwargs.items()},
        labels=(*labels, *absolute_labels),
    )


def _pose(value: Any, where: str) -> Pose:
    """A 4x4 pose of ``{translation: [x, y, z] m, rotation_deg: [theta-u] deg}``."""
    if not isinstance(value, dict) or set(value) != {"translation", "rotation_deg"}:
        raise ValueError(
            f"{where}: expected {{translation = [x, y, z], rotation_deg = [rx, ry, rz]}}, "
            f"got {value!r}"
        )
    parts = []
    for key in ("translation", "rotation_deg"):
        v = value[key]
        if not (
            isinstance(v, list | tuple)
            and len(v) == 3
            and all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for x in v
            )
        ):
            raise ValueError(f"{where}: {key} must be 3 finite numbers, got {v!r}")
        parts.append(np.asarray(v, dtype=np.float64))
    angle = float(np.linalg.norm(parts[1]))
    if angle >= 180.0:
        raise ValueError(
            f"{where}: rotation_deg is a theta-u vector below 180 deg, got {angle:.1f} deg"
        )
    return make_pose(parts[0], np.radians(parts[1]))
