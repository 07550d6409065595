"""Every tunable controller's search space, in one place (``smm-gym tune``).

A space maps a factory keyword to a ``Param``: a range (log-scaled for gains, dampings,
scales and counts that span decades) or a set of choices (the law, where L is taken). Each
controller's hand-chosen defaults are a point of its space (``default_point``, checked by the
tests): tuning enqueues it as its first trial, so it never ends worse than the default on the
tune split.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any

from smm_gym.controllers.registry import CONTROLLERS


@dataclass(frozen=True)
class Param:
    """A float or integer range ``[low, high]`` (``log``: sampled on a log scale), or
    ``choices``."""

    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    choices: tuple[Any, ...] | None = None

    def __post_init__(self) -> None:
        ranged = self.low is not None and self.high is not None
        if ranged == (self.choices is not None):
            raise ValueError("a Param is either a range (low, high) or choices, not both")
        if ranged and not (self.low < self.high and (not self.log or self.low > 0)):
            raise ValueError(f"bad range [{self.low}, {self.high}] (log={self.log})")

    def suggest(self, trial: Any, name: str) -> Any:
        """The trial's value (an ``optuna.Trial``)."""
        if self.choices is not None:
            return trial.suggest_categorical(name, list(self.choices))
        if self.integer:
            return trial.suggest_int(name, int(self.low), int(self.high), log=self.log)
        return trial.suggest_float(name, self.low, self.high, log=self.log)

    def contains(self, value: Any) -> bool:
        if self.choices is not None:
            return value in self.choices
        if self.integer and not (isinstance(value, int) and not isinstance(value, bool)):
            return False
        return isinstance(value, int | float) and self.low <= value <= self.high


GAIN = Param(1.0, 100.0, log=True)  # 1/s
MU = Param(1e-4, 1.0, log=True)  # LM damping
LAW = Param(choices=("lm", "adaptive-lm"))
_LM = {"mu_final": Param(1e-6, 1e-2, log=True), "mu_switch_iteration": Param(10, 400, True, True)}
_L_CHOICES = ("desired", "current", "mean", "mean-then-desired")
#: the luminance projected on a basis (DCT, PCA): how many components, and the law
_PROJECTED = {
    "components": Param(8, 128, log=True, integer=True),
    "gain": Param(0.5, 50.0, log=True),
    "mu": MU,
    **_LM,
    "law": LAW,
    "interaction": Param(choices=_L_CHOICES),
}

#: controller -> {factory keyword: Param}
SEARCH_SPACES: dict[str, dict[str, Param]] = {
    "photometric": {
        "gain": GAIN,
        "mu": MU,
        **_LM,
        "law": LAW,
        "interaction": Param(choices=_L_CHOICES),
    },
    "pgm": {
        "gain": GAIN,
        "mu": MU,
        "lambda_start": Param(1.0, 16.0, log=True),  # px
        "lambda_final": Param(0.25, 4.0, log=True),  # px
        "law": LAW,
        "interaction": Param(choices=_L_CHOICES),
    },
    "smm": {
        "gain": Param(3.0, 300.0, log=True),
        "mu": MU,
        "bandwidth": Param(1.0, 8.0, log=True),  # px
        "law": LAW,
        "interaction": Param(choices=(*_L_CHOICES, "current-if-planar")),
    },
    "dct": _PROJECTED,
    "pca": _PROJECTED,
    "homography": {
        "gain": Param(0.1, 10.0, log=True),
        "grid": Param(2, 6, integer=True),
    },
}


def search_space(controller: str) -> dict[str, Param]:
    """The space of ``controller``, checked against its factory's keywords."""
    if controller not in SEARCH_SPACES:
        raise ValueError(
            f"no search space for controller {controller!r}: tunable are {', '.join(SEARCH_SPACES)}"
        )
    space = SEARCH_SPACES[controller]
    keywords = inspect.signature(CONTROLLERS[controller][0]).parameters
    unknown = sorted(set(space) - set(keywords))
    if unknown:
        raise ValueError(f"search space of {controller!r} names unknown parameters {unknown}")
    return space


def default_point(controller: str) -> dict[str, Any]:
    """The controller's hand-chosen defaults of its space's parameters."""
    keywords = inspect.signature(CONTROLLERS[controller][0]).parameters
    space = search_space(controller)
    point = {name: keywords[name].default for name in space}
    outside = {n: v for n, v in point.items() if not space[n].contains(v)}
    if outside:
        raise ValueError(f"defaults of {controller!r} outside its search space: {outside}")
    return point


def check_fixed(controller: str, fixed: dict[str, Any]) -> dict[str, Any]:
    """Parameters held out of the search, checked as keywords of the controller's factory."""
    search_space(controller)  # a tunable controller
    keywords = inspect.signature(CONTROLLERS[controller][0]).parameters
    unknown = sorted(set(fixed) - set(keywords))
    if unknown:
        raise ValueError(f"{controller!r} has no parameters {unknown} to fix")
    return dict(fixed)


def budget_trials(budget: int) -> int:
    """A budget checked as a whole number of trials >= 1."""
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise ValueError(f"budget must be a whole number of trials >= 1, got {budget!r}")
    return budget
