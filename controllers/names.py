"""Earlier controller names and today's (CHANGELOG 0.4.0): the SMM study's readings are
presets addressed as ``smm@<preset>`` since 0.4.0, and ``gmm`` is ``pgm``.

A record written under an earlier name loads under today's, and a renamed controller's digest
is taken under its earlier name (``benchmark.fingerprint``), so its stored episodes still
match.
"""

from __future__ import annotations

#: The SMM study's readings, renamed ``smm-<preset>`` -> ``smm@<preset>`` in 0.4.0.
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
    """The name a renamed controller had before 0.4.0, under which its digest is taken; any
    other name unchanged."""
    base, sep, suffix = name.partition("/")
    return _EARLIER.get(base, base) + sep + suffix
