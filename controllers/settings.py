"""Named settings of a controller: ``C@published`` (its authors' or ViSP's published values) and
``C@tuned`` (the configuration ``smm-gym tune`` found on the tune split, shipped as a file).

A tuned configuration is data: ``controllers/tuned/C.json`` holds its parameters, the study's
digest, budget, episodes, seed, suite version and best tune score (``tuned_record``), written
by ``smm-gym tune --ship``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

TUNED = Path(__file__).resolve().parent / "tuned"
SETTINGS = ("published", "tuned")

#: controller -> (its factory's keyword arguments for the published setting, the source)
PUBLISHED: dict[str, tuple[dict[str, Any], str]] = {
    "photometric": (
        {"gain": 30.0, "mu": 0.01, "mu_final": 1e-4, "mu_switch_iteration": 90, "law": "lm"},
        "ViSP's photometric example (Collewet and Marchand): LM, gain 30/s, mu 0.01 then 1e-4",
    ),
    "pgm": (
        {"law": "gn", "interaction": "current", "gain": 4.0},
        "Crombez et al. (T-RO 2019): Gauss-Newton, 0.16 per 0.04 s iteration, L at the "
        "current image",
    ),
    "smm": (
        {
            "weights": "uniform",
            "variance": "raw",
            "covariance": "intensity",
            "law": "gn",
            "interaction": "desired",
            "gain": 10.0,
        },
        "the seed paper read literally (smm@paper): Gauss-Newton, L at I*",
    ),
    "dct": (
        {"components": 32, "gain": 5.0, "mu_switch_iteration": 50, "law": "lm"},
        "ViSP's vpLuminanceDCT example: 32 components, gain 5, mu 0.01 then 1e-4",
    ),
    "pca": (
        {"components": 32, "gain": 5.0, "mu_switch_iteration": 50, "law": "lm"},
        "ViSP's vpLuminancePCA example: 32 components, gain 5, mu 0.01 then 1e-4",
    ),
}


def split_setting(name: str) -> tuple[str, str | None]:
    """``"pgm@tuned"`` -> ``("pgm", "tuned")``; a name without ``@`` -> ``(name, None)``."""
    base, sep, setting = name.partition("@")
    if not sep:
        return name, None
    if setting not in SETTINGS:
        raise ValueError(
            f"unknown setting {setting!r} in {name!r}: expected one of {', '.join(SETTINGS)}"
        )
    return base, setting


def setting_parameters(base: str, setting: str) -> dict[str, Any]:
    """The keyword arguments of ``base`` at ``setting``."""
    if setting == "published":
        if base not in PUBLISHED:
            raise ValueError(
                f"{base!r} has no published setting: those of {', '.join(PUBLISHED)} are known"
            )
        return dict(PUBLISHED[base][0])
    return dict(tuned_record(base)["params"])


def tuned_record(base: str) -> dict[str, Any]:
    """The shipped tuned configuration of ``base`` (its JSON file in ``TUNED``)."""
    path = TUNED / f"{base}.json"
    if not path.is_file():
        raise ValueError(
            f"{base!r} has no tuned configuration ({path} is missing): run "
            f"`smm-gym tune --controller {base} --ship`"
        )
    return json.loads(path.read_text())
