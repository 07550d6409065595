"""What identifies a built controller's behaviour, for the results store's keys: a digest of its
configuration, so that a changed default (not only a changed argument) never reuses stored
episodes."""

from __future__ import annotations

import functools
import hashlib
from typing import Any

import numpy as np

#: Modules whose objects are described by their class alone: a learned model's weights are
#: covered by its file's digest (``smm_gym.baselines.sb3_policy.model_digest``).
OPAQUE_MODULES = ("torch", "stable_baselines3", "gymnasium")
#: How deep nested objects are described.
MAX_DEPTH = 8


def parameters_digest(policy: Any) -> str:
    """Short sha256 of a freshly built policy's attributes, recursively: numbers and strings by
    value, arrays by content, functions by qualified name, nested objects by class and
    attributes."""
    return hashlib.sha256(describe(policy).encode()).hexdigest()[:12]


def describe(value: Any, depth: int = 0, seen: frozenset[int] = frozenset()) -> str:
    """A canonical text of ``value`` (see ``parameters_digest``)."""
    if value is None or isinstance(value, bool | int | float | str):
        return repr(value)
    if isinstance(value, np.generic):
        return repr(value.item())
    if isinstance(value, np.ndarray):
        data = hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()[:16]
        return f"array({value.dtype}, {value.shape}, {data})"
    if depth >= MAX_DEPTH or id(value) in seen:
        return f"<{type(value).__qualname__}>"
    seen = seen | {id(value)}
    inner = functools.partial(describe, depth=depth + 1, seen=seen)
    if isinstance(value, list | tuple | set | frozenset):
        items = (
            sorted(map(inner, value)) if isinstance(value, set | frozenset) else map(inner, value)
        )
        return f"{type(value).__name__}[{', '.join(items)}]"
    if isinstance(value, dict):
        items = sorted(f"{inner(k)}: {inner(v)}" for k, v in value.items())
        return "{" + ", ".join(items) + "}"
    if isinstance(value, functools.partial):
        return f"partial({inner(value.func)}, {inner(value.args)}, {inner(value.keywords)})"
    kind = type(value)
    if kind.__module__.split(".")[0] in OPAQUE_MODULES:
        return f"<{kind.__module__}.{kind.__qualname__}>"
    if callable(value) and hasattr(value, "__qualname__"):
        return f"{getattr(value, '__module__', '')}.{value.__qualname__}"
    attributes = getattr(value, "__dict__", None)
    if attributes is None:
        return f"<{kind.__module__}.{kind.__qualname__}>"
    return f"{kind.__module__}.{kind.__qualname__}({inner(attributes)})"
