"""The robust variants of the direct controllers (``robust_weights``): IRLS
weights against occluders and an ``IlluminationField`` against lighting, composed with the
plain servo's feature and law.

- Weights: the photometric feature's residual is per pixel, so its weights act there; the
  mixtures' components each mix many pixels, so theirs act on the pixels before the mixture
  (``robust_on="pixels"``; docs/controllers.md compares the two). ``photometric-robust`` and
  ``pgm-robust`` start with Huber and switch to Tukey once the cost has fallen to a tenth;
  ``smm-robust`` keeps the weights at 1 until it has fallen to 0.3 (Huber's early reweighting,
  which pgm tolerates, cost SMM 3 of its 7 clean Table 2 starts). ``photometric-robust`` erodes
  its per-pixel weights over 3x3 pixels (``erosion=1``): the occluder's blurred edge is
  distrusted too.
- Lighting: the field (a smooth gain and bias estimated jointly with the motion on 7 x 7 bias
  nodes once the images are aligned, 19 x 19 within a few millimetres). The mixtures normalise
  a global gain and bias until it engages (``"affine+field"``); the photometric servo tracks
  the lighting's offset from its first frame from frame to frame until then
  (``"track+field"``, ``OffsetTracker``): the moments of a far view with an occluder in it are
  no lighting, and matching them cut its Occluded-variant starts from 5 to 2, while with the
  image as it was (``"field"``) the Lighting variant's drift lost it two of its clean starts.
- ``smm-robust`` takes L at the mean of the current and desired images (``smm@lm``'s law with
  L at I* converges from 38 of the 48 clean shells, with the mean from ``smm``'s 43) and
  halves its bandwidth from 2 px down to 0.5 px at each stall of the cost (``CoarseToFine``):
  what is left of a lighting change after the field, smooth, moves a finer mixture less (the
  fine stage of ``smm`` needs the adaptive law, which the IRLS weights rule out).

``normalization="none"`` gives the weights alone (the ``-robust`` servos of smm-gym 0.2, whose
``-illum`` servos were the weights and the field). The photometric variant runs at gain 20/s
rather than ViSP's 30: on this suite's area-filtered images 30 is past the stability limit of
the discrete loop (docs/benchmark.md).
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
