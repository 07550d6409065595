"""What identifies a built controller's behaviour, for the results store's keys: a digest of its
configuration, so that a changed default (not only a changed argument) never reuses stored
episodes; and a digest of the suite's own code, so that changed code never does either."""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
from pathlib import Path
from typing import Any

import numpy as np

from smm_gym.controllers.names import earlier_module, earlier_name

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
    module = earlier_module(kind.__module__)  # a moved class digests as it did
    if module.split(".")[0] in OPAQUE_MODULES:
        return f"<{module}.{kind.__qualname__}>"
    if callable(value) and hasattr(value, "__qualname__"):
        return f"{earlier_module(getattr(value, '__module__', '') or '')}.{value.__qualname__}"
    attributes = getattr(value, "__dict__", None)
    if attributes is None:
        return f"<{module}.{kind.__qualname__}>"
    if isinstance(attributes.get("name"), str):  # a renamed controller digests as it did
        attributes = {**attributes, "name": earlier_name(attributes["name"])}
    return f"{module}.{kind.__qualname__}({inner(attributes)})"


def factory_fingerprint(factory: Any, **kwargs: Any) -> str:
    """What identifies a controller given as a callable rather than a registry name: the
    callable (qualified name; a function's code and closure too) and the parameters of the
    policy it builds with ``kwargs`` (``parameters_digest``)."""
    text = describe(factory)
    code = getattr(factory, "__code__", None)
    if code is not None:
        closure = [cell.cell_contents for cell in getattr(factory, "__closure__", None) or ()]
        text += f" {_code_text(code)} {describe(closure)} {describe(factory.__defaults__)}"
    identity = hashlib.sha256(text.encode()).hexdigest()[:12]
    return f"callable-{identity}-{parameters_digest(factory(**kwargs))}"


def _code_text(code: Any) -> str:
    """A code object's bytecode, names and constants (nested code objects included)."""
    consts = [_code_text(c) if hasattr(c, "co_code") else repr(c) for c in code.co_consts]
    return f"{code.co_code.hex()} {code.co_names} {consts}"


#: Modules that present, compare or choose results and never change an episode (a task's
#: content is in its config digest): left out of ``source_digest``.
PRESENTATION = frozenset(
    {
        "smm_gym/cli.py",
        "smm_gym/evaluation/leaderboard.py",
        "smm_gym/evaluation/figures.py",
        "smm_gym/evaluation/headline.py",
        "smm_gym/evaluation/reproduce.py",
        "smm_gym/evaluation/comparisons.py",
        "smm_gym/evaluation/search_spaces.py",
        "smm_gym/evaluation/tuning.py",
        "smm_gym/evaluation/report.py",
        "smm_gym/evaluation/paper_claims.py",
        "smm_gym/baselines/model_card.py",
    }
)
#: The packages whose code (with their sub-packages') runs an episode.
SOURCE_PACKAGES = ("smm_gym", "smm_gym.envs", "smm_gym.controllers", "smm_gym.baselines")


@functools.cache
def source_digest() -> str:
    """Short sha256 (12 hex) of the suite's code that runs an episode: the syntax tree of every
    module of ``SOURCE_PACKAGES`` but ``PRESENTATION``, docstrings removed, so that comments,
    formatting and documentation do not count and any change of code does. A stored record is
    reused only by the code that wrote it (``evaluation.run_tasks``)."""
    digest = hashlib.sha256()
    for package in SOURCE_PACKAGES:
        spec = importlib.util.find_spec(package)
        if spec is None or not spec.submodule_search_locations:
            raise RuntimeError(f"the suite's package {package} is not importable")
        folder = Path(next(iter(spec.submodule_search_locations)))
        for path in sorted(folder.rglob("*.py")):
            name = f"{package.replace('.', '/')}/{path.relative_to(folder).as_posix()}"
            if name in PRESENTATION:
                continue
            tree = ast.parse(path.read_text(encoding="utf-8"))
            digest.update(f"{name}\n{ast.dump(_without_docstrings(tree))}\n".encode())
    return digest.hexdigest()[:12]


def _without_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:] or [ast.Pass()]
    return tree
