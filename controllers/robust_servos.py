"""The robust variants of the direct controllers: each plain servo with IRLS weights (Huber,
then Tukey once the cost has fallen to a tenth) and an affine photometric normalisation
(``smm_gym.controllers.robust``). The photometric feature's residual is per pixel, so its
weights act there; the mixtures' components each mix many pixels, so theirs act on the pixels
before the mixture (``robust_on="pixels"``; docs/controllers.md compares the two)."""

from __future__ import annotations

from typing import Any

from smm_gym.controllers.direct_servo import DirectServo
from smm_gym.controllers.pgm import pgm
from smm_gym.controllers.photometric import photometric
from smm_gym.controllers.robust import make_robust
from smm_gym.controllers.smm import smm

#: Arguments of make_robust that a robust factory accepts beside its plain servo's.
ROBUST_ARGUMENTS = (
    "estimator",
    "early",
    "switch_ratio",
    "scale_floor",
    "robust_on",
    "normalization",
)


def _split(kwargs: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    robust = {k: kwargs.pop(k) for k in list(kwargs) if k in ROBUST_ARGUMENTS}
    return kwargs, robust


def photometric_robust(**kwargs: Any) -> DirectServo:
    plain, robust = _split(kwargs)
    return make_robust(photometric(**plain), "photometric-robust", **robust)


def pgm_robust(**kwargs: Any) -> DirectServo:
    plain, robust = _split(kwargs)
    return make_robust(pgm(**plain), "pgm-robust", **{"robust_on": "pixels", **robust})


def smm_robust(**kwargs: Any) -> DirectServo:
    plain, robust = _split(kwargs)
    return make_robust(smm(**plain), "smm-robust", **{"robust_on": "pixels", **robust})
