"""Controllers by name, as ``smm-gym run --controller NAME`` and the harness know them."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

from smm_gym.baselines.sb3_policy import MODELS, SHIPPED, load, model_digest, shipped
from smm_gym.controllers.features.dct import dct
from smm_gym.controllers.features.pca import pca
from smm_gym.controllers.features.pgm import pgm
from smm_gym.controllers.features.photometric import photometric
from smm_gym.controllers.features.smm import SMM_PRESETS, smm, smm_fast, smm_paper, smm_preset
from smm_gym.controllers.geometric.homography import HomographyServo
from smm_gym.controllers.geometric.ibvs import IBVS
from smm_gym.controllers.geometric.pbvs import PBVS
from smm_gym.controllers.handover import hand_over
from smm_gym.controllers.names import current_name
from smm_gym.controllers.plugins import (
    check_parameters,
    check_policy,
    entry_point_controllers,
    is_import_path,
    package_of,
    resolve,
    warn_shadowed,
)
from smm_gym.controllers.robustness.robust_servos import pgm_robust, photometric_robust, smm_robust
from smm_gym.controllers.settings import SETTINGS, setting_parameters
from smm_gym.evaluation.fingerprint import parameters_digest
from smm_gym.evaluation.policy import Policy

#: The methods: name -> (factory accepting keyword overrides, one-line description).
CONTROLLERS: dict[str, tuple[Callable[..., Policy], str]] = {
    "smm": (smm, "Student's t mixture model VS (the seed paper), at its tuned setting"),
    "pgm": (pgm, "photometric Gaussian mixture VS (Crombez et al.), coarse-to-fine lambda_g"),
    "photometric": (photometric, "photometric VS (Collewet and Marchand), ViSP's LM schedule"),
    "dct": (dct, "photometric VS on the lowest zigzag DCT coefficients (ViSP)"),
    "pca": (pca, "photometric VS on a PCA basis learned from views around the goal (ViSP)"),
    "smm-robust": (smm_robust, "SMM on IRLS-reweighted pixels with a smooth lighting field"),
    "pgm-robust": (pgm_robust, "PGM on IRLS-reweighted pixels with a smooth lighting field"),
    "photometric-robust": (
        photometric_robust,
        "photometric VS on eroded IRLS weights with a smooth lighting field",
    ),
    "homography": (HomographyServo, "IBVS on a lattice tracked by an ECC homography"),
    "ibvs": (IBVS, "point-feature IBVS on landmark points the env reveals (privileged)"),
    "pbvs": (PBVS, "pose-based VS on the true pose error (privileged)"),
}

#: Each method's family, as ``smm-gym list`` groups them.
FAMILIES: dict[str, str] = {
    **dict.fromkeys(
        (
            "smm",
            "pgm",
            "photometric",
            "dct",
            "pca",
            "smm-robust",
            "pgm-robust",
            "photometric-robust",
        ),
        "direct",
    ),
    "homography": "geometric",
    "ibvs": "oracle",
    "pbvs": "oracle",
}

#: Named readings of a method, addressed as ``BASE@PRESET`` (``smm-gym list --presets``):
#: base -> preset -> (factory, one-line description). The SMM study's readings
#: (docs/smm-study.md) were named ``smm-PRESET`` in 0.3.1 (``controllers/names.py``).
PRESETS: dict[str, dict[str, tuple[Callable[..., Policy], str]]] = {
    "smm": {
        **{
            preset: (functools.partial(smm_preset, preset), summary)
            for preset, (_, summary) in SMM_PRESETS.items()
        },
        "paper": (smm_paper, "SMM with the paper's literal reading (uniform weights, sigma = I)"),
        "fast": (smm_fast, "SMM in float32 with tails cut at 64 px, for large images"),
    }
}


for _name, (_file, _text) in SHIPPED.items():
    if (MODELS / _file).exists():
        CONTROLLERS[_name] = (functools.partial(shipped, _name), _text + " (needs the rl extra)")
        FAMILIES[_name] = "learned"


#: A shipped pose regressor handing over to the direct servo at its tuned setting (the best
#: configuration the tune split found, ``controllers/tuned/smm.json``): name -> (far, near).
HANDOVERS = {
    "posereg+smm": ("posereg", "smm@tuned"),
    "posereg-6dof+smm": ("posereg-6dof", "smm@tuned"),
}
for _name, (_far, _near) in HANDOVERS.items():
    if _far in CONTROLLERS:
        CONTROLLERS[_name] = (
            functools.partial(hand_over, _far, _near, name=_name),
            f"{_far} until its own estimate is within 2 cm and 2 deg, then {_near}",
        )
        FAMILIES[_name] = "learned"


#: Name suffixes that set the depth of a direct servo's L: ``smm@tuned/depth-map`` is
#: ``smm@tuned`` on the desired view's depth map (``depth="map"``), ``/depth-plane`` on the plane
#: estimated online (``current_depth="estimated"``; per-pixel features with L at the current
#: image only); without a suffix, the constant Z*.
DEPTH_SUFFIXES: dict[str, dict[str, Any]] = {
    "/depth-map": {"depth": "map"},
    "/depth-plane": {"current_depth": "estimated"},
}

BUILTIN = frozenset(CONTROLLERS)
_PLUGINS = entry_point_controllers()
warn_shadowed(set(_PLUGINS), set(BUILTIN))
CONTROLLERS.update({k: v for k, v in _PLUGINS.items() if k not in BUILTIN})
FAMILIES.update({k: "plug-in" for k in CONTROLLERS if k not in BUILTIN})


def plugin_source(name: str) -> dict[str, str] | None:
    """Where a plug-in controller comes from: its import path and, when an installed
    distribution provides it, that package and version; None for the suite's own."""
    if is_import_path(name):
        path = name
    elif name in CONTROLLERS and name not in BUILTIN:
        path = CONTROLLERS[name][0].import_path
    else:
        return None
    return {"import_path": path, **(package_of(path) or {})}


def controller_fingerprint(name: str, /, **overrides: Any) -> str:
    """What identifies a controller's behaviour beyond the suite's version: the digest of its
    built configuration (defaults included: a changed default never reuses stored episodes)
    and, for a learned controller (shipped or ``sb3:PATH``), of its model file."""
    parts = [parameters_digest(make_controller(name, **overrides))]
    if name.startswith("sb3:"):
        parts.append(model_digest(name[4:]))
    elif name in SHIPPED:
        parts.append(model_digest(MODELS / SHIPPED[name][0]))
    elif name in HANDOVERS:
        parts.append(model_digest(MODELS / SHIPPED[HANDOVERS[name][0]][0]))
    source = plugin_source(name)
    if source is not None:  # a new release of the plug-in's package never reuses episodes
        parts.append(source.get("version", "local"))
    return "-".join(parts)


def make_controller(name: str, /, **overrides: Any) -> Policy:
    """Build a controller by name, with keyword overrides of its parameters.

    ``sb3:PATH`` loads a saved learned model (code execution: load only files you trust);
    ``module:factory`` imports a plug-in (``controllers/plugins.py``); ``C@published`` and
    ``C@tuned`` are ``C`` at a named setting (``controllers/settings.py``), ``C@PRESET`` one
    of its ``PRESETS``; ``C/depth-map`` and ``C/depth-plane`` set the depth of its L
    (``DEPTH_SUFFIXES``). A name of 0.3.1 (``names.RENAMED``) builds today's."""
    if name.startswith("sb3:"):
        return load(name[4:], **overrides)
    if is_import_path(name):
        factory = resolve(name)
        check_parameters(factory, overrides, name)
        return check_policy(factory(**overrides), name)
    name = current_name(name)
    for suffix, extra in DEPTH_SUFFIXES.items():
        if name.endswith(suffix):
            policy = make_controller(name.removesuffix(suffix), **{**extra, **overrides})
            policy.name = name
            return policy
    base, _, setting = name.partition("@")
    if setting in SETTINGS:
        policy = make_controller(base, **{**setting_parameters(base, setting), **overrides})
        policy.name = name
        return policy
    if setting:
        if setting not in PRESETS.get(base, {}):
            raise ValueError(
                f"unknown setting or preset {setting!r} in {name!r}: expected "
                f"{' or '.join(SETTINGS)}{', or a preset of ' + base if base in PRESETS else ''}"
                f" (`smm-gym list --presets` shows them)"
            )
        factory = PRESETS[base][setting][0]
    elif name in CONTROLLERS:
        factory = CONTROLLERS[name][0]
    else:
        raise ValueError(
            f"unknown controller {name!r}: expected one of {', '.join(CONTROLLERS)}, "
            "C@published, C@tuned, a preset C@PRESET (`smm-gym list --presets`), sb3:PATH or "
            "an import path module:factory"
        )
    check_parameters(factory, overrides, name)
    policy = factory(**overrides)  # a TypeError from inside is a bug: it keeps its traceback
    return policy if name in BUILTIN or setting else check_policy(policy, name)
