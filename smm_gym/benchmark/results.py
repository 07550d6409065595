"""Append-only JSONL store of episode records: one flushed line per finished episode.

A record is a JSON object with at least ``env``, ``controller``, ``scenario``, ``episode``,
``seed`` and ``config`` (a digest of the env and controller arguments); these form its key, so a
rerun with the same output path skips the episodes already stored. A line that does not parse
(for example the last one of a killed run) is reported and skipped, never silently dropped or
fatal; appends always start on a fresh line.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

KEY_FIELDS = ("env", "controller", "scenario", "episode", "seed", "config")


class MalformedRecordWarning(UserWarning):
    """A results line that is not a JSON object with the key fields."""


def config_digest(**arguments: Any) -> str:
    """Short stable digest of the arguments that change an episode's result."""
    text = json.dumps(arguments, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def record_key(record: dict[str, Any]) -> tuple:
    return tuple(record[k] for k in KEY_FIELDS)


def read_records(path: str | Path) -> list[dict[str, Any]]:
    """Every well-formed record of a JSONL file (a MalformedRecordWarning for each bad line)."""
    return list(_iter_records(Path(path)))


def _iter_records(path: Path) -> Iterator[dict[str, Any]]:
    if not path.exists():
        return
    with path.open(encoding="utf-8") as handle:
        for number, line in enumerate(handle, start=1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
                if not isinstance(record, dict):
                    raise ValueError("not a JSON object")
                record_key(record)
            except (ValueError, KeyError) as exc:
                warnings.warn(
                    f"{path}:{number}: skipped a malformed record ({exc})",
                    MalformedRecordWarning,
                    stacklevel=2,
                )
                continue
            yield record


class ResultStore:
    """The records of one JSONL file, appended to as episodes finish."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.records = read_records(self.path)
        self._keys = {record_key(r) for r in self.records}

    def __contains__(self, key: tuple) -> bool:
        return key in self._keys

    def append(self, record: dict[str, Any]) -> None:
        """Write one record as one line, flushed and synced to disk before returning."""
        line = json.dumps(record, allow_nan=True, default=_plain) + "\n"
        with self.path.open("a+b") as handle:
            handle.seek(0, os.SEEK_END)
            if handle.tell() > 0:
                handle.seek(-1, os.SEEK_END)
                if handle.read(1) != b"\n":  # a killed run left half a line
                    handle.write(b"\n")
            handle.write(line.encode("utf-8"))
            handle.flush()
            os.fsync(handle.fileno())
        self.records.append(record)
        self._keys.add(record_key(record))

    def extend(self, records: Iterable[dict[str, Any]]) -> None:
        for record in records:
            self.append(record)


def _plain(value: Any) -> Any:
    """JSON fallback for numpy scalars and arrays."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__} in a results record")
