"""The robust variants of the direct controllers: IRLS weights against occluders
(``robust_weights``) and an ``IlluminationField`` against lighting, composed with the plain
servo's feature and law. docs/controllers.md, "Robust variants", gives the measurements
behind each choice.

- Weights: on the feature residual for the photometric servo (one row per pixel), on the
  pixels before the feature for the mixtures (``robust_on="pixels"``). ``photometric-robust``
  and ``pgm-robust`` start with Huber and switch to Tukey once the cost has fallen to a tenth;
  ``smm-robust`` keeps unit weights until it has fallen to 0.3. ``photometric-robust`` erodes
  its per-pixel weights over 3 x 3 pixels (``erosion=1``).
- Lighting: the field, a smooth gain and bias on 7 x 7 bias nodes once the images are aligned
  and 19 x 19 near the goal. Until it engages the mixtures normalise a global gain and bias
  (``"affine+field"``), and the photometric servo tracks the lighting's offset from frame to
  frame (``"track+field"``, ``OffsetTracker``).
- ``smm-robust``: L at the mean of the current and desired images, ``smm@lm``'s law, and a
  bandwidth halved from 2 to 0.5 px at each stall of the cost (``CoarseToFine``).
- ``photometric-robust`` runs at a gain of 20/s (1/s). ViSP's 30 is past the discrete loop's
  stability limit on this suite's area-filtered images (docs/benchmark.md).

``normalization="none"`` gives the weights alone.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from smm_gym.controllers.direct_servo import DirectServo
from smm_gym.controllers.features.pgm import pgm
from smm_gym.controllers.features.photometric import photometric
from smm_gym.controllers.features.smm import SMM_PRESETS, smm
from smm_gym.controllers.robustness.robust_weights import make_robust

#: Arguments of make_robust that a robust factory accepts beside its plain servo's.
ROBUST_ARGUMENTS = (
    "estimator",
    "early",
    "switch_ratio",
    "scale_floor",
    "robust_on",
    "normalization",
    "erosion",
)


def _variant(
    plain: Callable[..., DirectServo], name: str, defaults: dict[str, Any], **robust_defaults: Any
) -> Callable[..., DirectServo]:
    def factory(**kwargs: Any) -> DirectServo:
        robust = {k: kwargs.pop(k) for k in list(kwargs) if k in ROBUST_ARGUMENTS}
        servo = plain(**{**defaults, **kwargs})
        return make_robust(servo, name, **{**robust_defaults, **robust})

    factory.__name__ = factory.__qualname__ = name.replace("-", "_")
    factory.__doc__ = f"``{name}``: {plain.__name__} with {robust_defaults} (module docstring)."
    return factory


photometric_robust = _variant(
    photometric, "photometric-robust", {"gain": 20.0}, erosion=1, normalization="track+field"
)
pgm_robust = _variant(pgm, "pgm-robust", {}, robust_on="pixels", normalization="affine+field")
#: the SMM variant keeps the law it was measured with (``smm@lm``'s): the IRLS weights change
#: the cost from one iteration to the next, which the adaptive law's gain ratio cannot tell
#: from a failed step
smm_robust = _variant(
    smm,
    "smm-robust",
    {**SMM_PRESETS["lm"][0], "interaction": "mean", "bandwidth": 0.5, "coarse_to_fine": 2.0},
    robust_on="pixels",
    early="l2",
    switch_ratio=0.3,
    normalization="affine+field",
)
