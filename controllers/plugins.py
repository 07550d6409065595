"""Controllers from outside the suite: by import path and by entry point.

``module:factory`` (or ``module:Class``, or ``module:object.attr``) names any callable that
returns a Policy; it is imported when a controller is built, in every worker. Installed
packages register named controllers in the entry-point group ``smm_gym.controllers``
(``[project.entry-points."smm_gym.controllers"] my-servo = "mypkg.servo:my_servo"``), which then
appear in ``smm-gym list`` beside the built-in ones. Every failure is a ValueError naming the
controller, what went wrong and the fix.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect
import sys
from collections.abc import Callable
from typing import Any

from smm_gym.evaluation.policy import Policy

#: Entry-point group of installed controllers.
ENTRY_POINT_GROUP = "smm_gym.controllers"


def is_import_path(name: str) -> bool:
    """Whether a controller name is a ``module:attribute`` import path (``sb3:PATH`` is not)."""
    return ":" in name and not name.startswith("sb3:")


def resolve(path: str) -> Callable[..., Any]:
    """The callable an import path ``module:attribute`` names."""
    module_name, _, attribute = path.partition(":")
    if not module_name or not attribute:
        raise ValueError(f"controller {path!r}: expected an import path module:factory")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # ImportError or any error raised while importing it
        raise ValueError(
            f"controller {path!r}: module {module_name!r} does not import "
            f"({type(exc).__name__}: {exc}); install it or run from the directory that holds it"
        ) from None
    target: Any = module
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise ValueError(
                f"controller {path!r}: module {module_name!r} has no attribute {attribute!r}"
            )
        target = getattr(target, part)
    if not callable(target):
        raise ValueError(
            f"controller {path!r}: {attribute!r} is a {type(target).__name__}, not a factory or "
            "class returning a Policy"
        )
    return target


def check_parameters(factory: Callable[..., Any], overrides: dict[str, Any], name: str) -> None:
    """A ValueError naming the parameters if ``factory`` cannot be called with ``overrides``
    (a keyword it does not take, or a required one missing), before it is called: a
    TypeError raised inside a factory is a bug, and surfaces with its traceback."""
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):  # no signature to read (a builtin): the call will tell
        return
    try:
        signature.bind(**overrides)
    except TypeError as exc:
        takes = ", ".join(
            p.name for p in signature.parameters.values() if p.kind is not p.VAR_KEYWORD
        )
        raise ValueError(
            f"bad parameters {overrides} for controller {name!r}: {exc} (it takes: "
            f"{takes or 'no parameters'})"
        ) from None


def check_policy(policy: Any, name: str) -> Policy:
    """``policy`` if it has the Policy interface (``reset`` and ``act``; a missing ``name``,
    ``privileged`` or ``diagnostics`` is set to the controller's name, False and ``{}``),
    else a ValueError naming what is missing."""
    missing = [m for m in ("reset", "act") if not callable(getattr(policy, m, None))]
    if missing:
        raise ValueError(
            f"controller {name!r} built a {type(policy).__name__}, not a Policy (no "
            f"{' or '.join(f'{m}()' for m in missing)}): return an object with "
            "reset(observation, info) and act(observation, info)"
        )
    for attribute, default in (("name", name), ("privileged", False), ("diagnostics", {})):
        if not hasattr(policy, attribute):
            setattr(policy, attribute, default)
    return policy


def package_of(path: str) -> dict[str, str] | None:
    """``{"package": distribution, "version": its version}`` of the installed distribution
    that provides an import path's top-level module, or None (a local module)."""
    top = path.partition(":")[0].split(".")[0]
    names = importlib.metadata.packages_distributions().get(top, [])
    if not names:
        return None
    return {"package": names[0], "version": importlib.metadata.version(names[0])}


def entry_point_controllers() -> dict[str, tuple[Callable[..., Policy], str]]:
    """Installed controllers: entry-point name -> (factory, description); each is imported
    only when it is built (the registry leaves out, with ``warn_shadowed``, a name a built-in
    controller holds)."""
    found: dict[str, tuple[Callable[..., Policy], str]] = {}
    for entry in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = entry.dist
        origin = f"{dist.name} {dist.version}" if dist is not None else "an installed package"
        found[entry.name] = (
            _lazy(entry.value),
            f"plug-in {entry.value} (from {origin})",
        )
    return found


def _lazy(path: str) -> Callable[..., Policy]:
    def factory(**overrides: Any) -> Policy:
        target = resolve(path)
        check_parameters(target, overrides, path)
        return target(**overrides)

    factory.import_path = path  # type: ignore[attr-defined]
    return factory


def warn_shadowed(names: set[str], builtin: set[str]) -> None:
    """Report entry points whose names a built-in controller already holds."""
    for name in sorted(names & builtin):
        print(
            f"smm-gym: warning: the plug-in controller {name!r} is shadowed by the built-in one",
            file=sys.stderr,
        )
