"""Controllers by name, as ``smm-gym run --controller NAME`` and the harness know them."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

from smm_gym.baselines.sb3_policy import MODELS, SHIPPED, load, model_digest, shipped
from smm_gym.benchmark.fingerprint import parameters_digest
from smm_gym.benchmark.policy import Policy
from smm_gym.controllers.dct import dct
from smm_gym.controllers.handover import hand_over
from smm_gym.controllers.homography import HomographyServo
from smm_gym.controllers.ibvs import IBVS
from smm_gym.controllers.pbvs import PBVS
from smm_gym.controllers.pca import pca
from smm_gym.controllers.pgm import pgm
from smm_gym.controllers.photometric import photometric
from smm_gym.controllers.plugins import (
    check_parameters,
    check_policy,
    entry_point_controllers,
    is_import_path,
    package_of,
    resolve,
    warn_shadowed,
)
from smm_gym.controllers.robust_servos import pgm_robust, photometric_robust, smm_robust
from smm_gym.controllers.settings import setting_parameters, split_setting
from smm_gym.controllers.smm import SMM_PRESETS, smm, smm_fast, smm_paper, smm_preset

#: name -> (factory accepting keyword overrides, one-line description)
CONTROLLERS: dict[str, tuple[Callable[..., Policy], str]] = {
    "smm": (
        smm,
        "Student's t mixture model VS (seed paper): adaptive LM, L at the mean image then at I* "
        "(at the current image on Planar3DoF), the depth of the plane estimated online as a "
        "feature far from the goal (depth prior), both mixtures over Z(I*), 2 px halved at each "
        "noise stall down to 0.5 px, then constant-mu LM",
    ),
    **{
        name: (functools.partial(smm_preset, name), summary)
        for name, (_, summary) in SMM_PRESETS.items()
    },
    "smm-paper": (smm_paper, "SMM with the paper's literal reading (uniform weights, sigma = I)"),
    "smm-fast": (smm_fast, "SMM in float32 with tails cut at 64 px, for large images"),
    "pgm": (pgm, "photometric Gaussian mixture VS, coarse-to-fine lambda_g"),
    "gmm": (pgm, "alias of pgm"),
    "photometric": (photometric, "Collewet-Marchand photometric VS, ViSP's LM schedule"),
    "dct": (dct, "photometric VS on the lowest zigzag DCT coefficients (ViSP vpLuminanceDCT)"),
    "pca": (pca, "photometric VS on a PCA basis learned from views around the goal (ViSP)"),
    "photometric-robust": (
        photometric_robust,
        "photometric VS with eroded IRLS weights and a smooth lighting field",
    ),
    "pgm-robust": (pgm_robust, "PGM on pixels reweighted by IRLS, with a smooth lighting field"),
    "smm-robust": (
        smm_robust,
        "SMM on pixels reweighted by IRLS, a smooth lighting field, L at the mean image, "
        "2 -> 0.5 px",
    ),
    "homography": (
        HomographyServo,
        "IBVS on a lattice of the desired image tracked by an ECC homography (large motions)",
    ),
    "ibvs": (IBVS, "point-feature IBVS on privileged landmark points (privileged)"),
    "pbvs": (PBVS, "pose-based VS oracle on the true pose error (privileged)"),
}


for _name, (_file, _text) in SHIPPED.items():
    if (MODELS / _file).exists():
        CONTROLLERS[_name] = (functools.partial(shipped, _name), _text + " (needs the rl extra)")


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
    ``C@tuned`` are ``C`` at a named setting (``controllers/settings.py``), named so;
    ``C/depth-map`` and ``C/depth-plane`` set the depth of its L (``DEPTH_SUFFIXES``)."""
    if name.startswith("sb3:"):
        return load(name[4:], **overrides)
    for suffix, extra in DEPTH_SUFFIXES.items():
        if name.endswith(suffix):
            policy = make_controller(name.removesuffix(suffix), **{**extra, **overrides})
            policy.name = name
            return policy
    base, setting = (name, None) if is_import_path(name) else split_setting(name)
    if setting is not None:
        policy = make_controller(base, **{**setting_parameters(base, setting), **overrides})
        policy.name = name
        return policy
    if is_import_path(name):
        factory = resolve(name)
    elif name in CONTROLLERS:
        factory = CONTROLLERS[name][0]
    else:
        raise ValueError(
            f"unknown controller {name!r}: expected one of {', '.join(CONTROLLERS)}, "
            "sb3:PATH or an import path module:factory"
        )
    check_parameters(factory, overrides, name)
    policy = factory(**overrides)  # a TypeError from inside is a bug: it keeps its traceback
    return policy if name in BUILTIN else check_policy(policy, name)
