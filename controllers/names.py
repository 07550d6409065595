"""Controller names and module paths of 0.3.1, and today's (CHANGELOG.md, Unreleased): the
SMM study's readings are presets addressed as ``smm@<preset>``, ``gmm`` is ``pgm``, the
controllers live in sub-packages by kind, and ``smm_gym.benchmark`` is ``smm_gym.evaluation``.

A record written under an earlier name loads under today's, and a renamed controller or a
moved class is digested under its earlier name (``evaluation.fingerprint``), so its stored
episodes still match.
"""

from __future__ import annotations

#: The SMM study's readings, renamed ``smm-<preset>`` -> ``smm@<preset>`` after 0.3.1.
SMM_PRESET_NAMES = (
    "lm",
    "lm-mean",
    "desired",
    "current",
    "gn",
    "uniform",
    "nu3",
    "gauss",
    "h1",
    "h4",
    "h8",
    "mean",
    "handback",
    "single-scale",
    "fine1",
    "iso",
    "0.3",
    "own",
    "own-exact",
    "at-current",
    "at-current-estimated",
    "estimated",
    "mean-then-desired",
    "floor-stop",
    "c2f",
    "without-depth-prior",
    "mean-depth-prior",
    "at-current-depth-prior",
    "paper",
    "fast",
)

#: earlier name -> today's
RENAMED: dict[str, str] = {
    "gmm": "pgm",
    **{f"smm-{preset}": f"smm@{preset}" for preset in SMM_PRESET_NAMES},
}
_EARLIER = {new: old for old, new in RENAMED.items() if old != "gmm"}


def current_name(name: str) -> str:
    """Today's name of a controller named ``name`` (itself if it was never renamed); a name
    suffix (``/depth-map``) is kept."""
    base, sep, suffix = name.partition("/")
    return RENAMED.get(base, base) + sep + suffix


def earlier_name(name: str) -> str:
    """The name a renamed controller had in 0.3.1, under which its digest is taken; any
    other name unchanged."""
    base, sep, suffix = name.partition("/")
    return _EARLIER.get(base, base) + sep + suffix


#: today's module -> the module it was in 0.3.1
MOVED_MODULES: dict[str, str] = {
    "smm_gym.controllers.depth.depth_prior": "smm_gym.controllers.depth_prior",
    "smm_gym.controllers.depth.plane_depth": "smm_gym.controllers.plane_depth",
    "smm_gym.controllers.features.base": "smm_gym.controllers.feature",
    "smm_gym.controllers.features.ccs_products": "smm_gym.controllers.ccs_products",
    "smm_gym.controllers.features.dct": "smm_gym.controllers.dct",
    "smm_gym.controllers.features.luminance_mapping": "smm_gym.controllers.luminance_mapping",
    "smm_gym.controllers.features.pca": "smm_gym.controllers.pca",
    "smm_gym.controllers.features.pgm": "smm_gym.controllers.pgm",
    "smm_gym.controllers.features.photometric": "smm_gym.controllers.photometric",
    "smm_gym.controllers.features.smm": "smm_gym.controllers.smm",
    "smm_gym.controllers.features.smm_evaluators": "smm_gym.controllers.smm_evaluators",
    "smm_gym.controllers.geometric.homography": "smm_gym.controllers.homography",
    "smm_gym.controllers.geometric.ibvs": "smm_gym.controllers.ibvs",
    "smm_gym.controllers.geometric.pbvs": "smm_gym.controllers.pbvs",
    "smm_gym.controllers.laws.control_laws": "smm_gym.controllers.laws",
    "smm_gym.controllers.laws.schedules": "smm_gym.controllers.schedules",
    "smm_gym.controllers.robustness.illumination": "smm_gym.controllers.illumination",
    "smm_gym.controllers.robustness.normalization": "smm_gym.controllers.normalization",
    "smm_gym.controllers.robustness.offset_tracker": "smm_gym.controllers.offset_tracker",
    "smm_gym.controllers.robustness.robust_servos": "smm_gym.controllers.robust_servos",
    "smm_gym.controllers.robustness.robust_weights": "smm_gym.controllers.robust",
    "smm_gym.evaluation.comparisons": "smm_gym.benchmark.comparisons",
    "smm_gym.evaluation.figures": "smm_gym.benchmark.figures",
    "smm_gym.evaluation.fingerprint": "smm_gym.benchmark.fingerprint",
    "smm_gym.evaluation.harness": "smm_gym.benchmark.harness",
    "smm_gym.evaluation.headline": "smm_gym.benchmark.headline",
    "smm_gym.evaluation.leaderboard": "smm_gym.benchmark.leaderboard",
    "smm_gym.evaluation.metrics": "smm_gym.benchmark.metrics",
    "smm_gym.evaluation.parallax_starts": "smm_gym.benchmark.parallax_starts",
    "smm_gym.evaluation.policy": "smm_gym.benchmark.policy",
    "smm_gym.evaluation.reproduce": "smm_gym.benchmark.reproduce",
    "smm_gym.evaluation.results": "smm_gym.benchmark.results",
    "smm_gym.evaluation.runner": "smm_gym.benchmark.evaluation",
    "smm_gym.evaluation.scenario_files": "smm_gym.benchmark.scenario_files",
    "smm_gym.evaluation.scenarios": "smm_gym.benchmark.scenarios",
    "smm_gym.evaluation.search_spaces": "smm_gym.benchmark.search_spaces",
    "smm_gym.evaluation.splits": "smm_gym.benchmark.splits",
    "smm_gym.evaluation.tuning": "smm_gym.benchmark.tuning",
}


def earlier_module(module: str) -> str:
    """The module path a class or function had in 0.3.1 (digests use it)."""
    return MOVED_MODULES.get(module, module)
