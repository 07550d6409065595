"""Append-only JSONL store of episode records: one flushed line per finished episode.

A record is a JSON object with at least ``env``, ``controller``, ``scenario``, ``episode``,
``seed`` and ``config`` (a digest of the env and controller arguments by content, ``canonical``);
these form its key, so a rerun with the same output path skips the episodes already stored. A
line that does not parse or is not such an object (for example the last one of a killed run) is
reported and skipped, never silently dropped or fatal; appends always start on a fresh line.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import filelock
import numpy as np

from smm_gym.controllers.names import current_name
from smm_gym.evaluation.fingerprint import describe

KEY_FIELDS = ("env", "controller", "scenario", "episode", "seed", "config")


class MalformedRecordWarning(UserWarning):
    """A results line that is not a JSON object with the key fields."""


def config_digest(**arguments: Any) -> str:
    """Short stable digest (12 hex) of the arguments that change an episode's result, from
    their canonical form (``canonical``): arguments that are plain JSON keep the digest they
    had in smm-gym 0.3.1."""
    text = json.dumps(canonical(arguments), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def canonical(value: Any) -> Any:
    """The JSON form of an argument that identifies it by content: plain JSON as it is; a
    numpy array as its dtype, shape and the sha256 of its bytes; a path to an existing file
    (a ``str`` or ``Path``) as the path and the sha256 of its content (a file edited in place is
    a new configuration); numpy scalars by value; any other object by its class and attributes
    (``fingerprint.describe``)."""
    if value is None or isinstance(value, bool | int | float):
        return value
    if isinstance(value, str | Path):
        return _file_or_text(value)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        data = hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()
        return {"__array__": [str(value.dtype), list(value.shape), data]}
    if isinstance(value, dict):
        return {str(k): canonical(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [canonical(v) for v in value]
    return {"__object__": describe(value)}


def _file_or_text(value: str | Path) -> Any:
    path = Path(value)
    try:
        is_file = path.is_file()
    except (OSError, ValueError):  # a name too long or with a NUL byte is no path
        is_file = False
    if not is_file:
        return str(value)
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return {"__file__": [str(value), digest.hexdigest()]}


def record_key(record: dict[str, Any]) -> tuple:
    """``KEY_FIELDS`` of a record; a KeyError or ValueError if it has not got them."""
    key = tuple(record[k] for k in KEY_FIELDS)
    for name, item in zip(KEY_FIELDS, key, strict=True):
        if not isinstance(item, str | int) or isinstance(item, bool):
            raise ValueError(f"{name} is {item!r}, expected a string or an integer")
    return key


def read_records(path: str | Path) -> list[dict[str, Any]]:
    """Every well-formed record of a JSONL file (a MalformedRecordWarning for each bad line)."""
    return _read_from(Path(path), 0, 0)[0]


def _read_from(path: Path, offset: int, line: int) -> tuple[list[dict[str, Any]], int, int]:
    """The records of the lines from byte ``offset`` (line ``line``) on, with the offset and
    line number after them."""
    if not path.exists():
        return [], offset, line
    with path.open("rb") as handle:
        handle.seek(offset)
        data = handle.read()
    records = []
    lines = data.split(b"\n")
    for number, text in enumerate(lines, start=line + 1):
        if not text.strip():
            continue
        try:
            record = json.loads(text)
            if not isinstance(record, dict):
                raise ValueError(f"a JSON {type(record).__name__}, not an object")
            record_key(record)
            record["controller"] = current_name(record["controller"])  # names of 0.3.1
        except (ValueError, KeyError) as exc:
            warnings.warn(
                f"{path}:{number}: skipped a malformed record ({type(exc).__name__}: {exc})",
                MalformedRecordWarning,
                stacklevel=3,
            )
            continue
        records.append(record)
    return records, offset + len(data), line + len(lines) - 1


class ResultStore:
    """The records of one JSONL file, shared by every process that writes to it.

    Appends hold the store's lock (``PATH.lock``, a ``filelock.FileLock``); an episode is
    claimed before it runs (``claim``: a file in ``PATH.claims/`` naming this host and
    process), so that two runs on one store share the work and neither runs or writes an
    episode the other has claimed. A claim whose process has died on this host is taken over;
    ``refresh`` reads what other writers appended since."""

    def __init__(
        self, path: str | Path, accept: Callable[[dict[str, Any]], bool] | None = None
    ) -> None:
        """``accept`` tells the records that count as done (all, by default): an episode
        whose only records it refuses can be claimed and run again."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.claims = self.path.with_name(self.path.name + ".claims")
        self._lock = filelock.FileLock(self.path.with_name(self.path.name + ".lock"))
        self._accept = accept or (lambda record: True)
        self.records: list[dict[str, Any]] = []
        self._accepted: dict[tuple, dict[str, Any]] = {}
        self._offset = self._line = 0
        self.refresh()

    def __contains__(self, key: tuple) -> bool:
        """Whether an accepted record of episode ``key`` is stored (as of the last read)."""
        return key in self._accepted

    def get(self, key: tuple) -> dict[str, Any] | None:
        """The last accepted record of episode ``key`` (as of the last read), or None."""
        return self._accepted.get(key)

    def refresh(self) -> list[dict[str, Any]]:
        """Read the records appended since the last read; return them. Writers append under
        the lock, so a line without its newline seen under it was left by a killed writer:
        it is reported as malformed."""
        with self._lock:
            new, self._offset, self._line = _read_from(self.path, self._offset, self._line)
        self.records += new
        self._accepted.update((record_key(r), r) for r in new if self._accept(r))
        return new

    def append(self, record: dict[str, Any]) -> None:
        """Write one record as one line, flushed and synced to disk before returning."""
        line = json.dumps(record, allow_nan=True, default=_plain) + "\n"
        with self._lock, self.path.open("a+b") as handle:
            handle.seek(0, os.SEEK_END)
            if handle.tell() > 0:
                handle.seek(-1, os.SEEK_END)
                if handle.read(1) != b"\n":  # a killed run left half a line
                    handle.write(b"\n")
            handle.write(line.encode("utf-8"))
            handle.flush()
            os.fsync(handle.fileno())
        self.refresh()

    def extend(self, records: Iterable[dict[str, Any]]) -> None:
        for record in records:
            self.append(record)

    def claim(self, key: tuple) -> bool:
        """Whether this process may run the episode ``key``: True once it holds the claim
        (made now, already its own, or taken over from a process that died on this host),
        False while another live writer holds it or once an accepted record of it is stored."""
        path = self._claim_path(key)
        with self._lock:
            self.refresh()
            if key in self._accepted:
                return False
            if path.exists():
                owner = _read_owner(path)
                if owner == _OWNER:
                    return True
                if owner is not None and not _dead(owner):
                    return False
            self.claims.mkdir(exist_ok=True)
            temporary = path.with_suffix(".tmp")
            temporary.write_text(json.dumps({**_OWNER, "key": list(key)}))
            os.replace(temporary, path)
            return True

    def release(self, key: tuple) -> None:
        """Give up this process's claim on ``key`` (once its record is written, or failed)."""
        path = self._claim_path(key)
        with self._lock:
            if path.exists() and _read_owner(path) == _OWNER:
                path.unlink()

    def _claim_path(self, key: tuple) -> Path:
        name = hashlib.sha256(json.dumps(list(key)).encode()).hexdigest()[:24]
        return self.claims / f"{name}.json"


#: Who holds a claim: this host and process.
_OWNER = {"host": socket.gethostname(), "pid": os.getpid()}


def _read_owner(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
        return {"host": data["host"], "pid": data["pid"]}
    except (OSError, ValueError, KeyError, TypeError):
        return None  # unreadable: nobody's


def _dead(owner: dict[str, Any]) -> bool:
    """Whether a claim's process is known to have ended (only a process on this host can be
    checked: another host's claim is taken to be alive)."""
    if owner["host"] != _OWNER["host"]:
        return False
    try:
        os.kill(int(owner["pid"]), 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def _plain(value: Any) -> Any:
    """JSON fallback for numpy scalars and arrays."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__} in a results record")


class atomic_text:
    """Write a text file through a temporary sibling, renamed into place at the end."""

    def __init__(self, path: Path) -> None:
        self.path, self.tmp = Path(path), Path(path).with_suffix(Path(path).suffix + ".tmp")

    def __enter__(self):
        self.handle = self.tmp.open("w", newline="", encoding="utf-8")
        return self.handle

    def __exit__(self, kind, value, traceback) -> None:
        self.handle.close()
        if kind is None:
            self.tmp.replace(self.path)
        else:
            self.tmp.unlink(missing_ok=True)
