"""Student's t mixture model (SMM) visual servoing, after Mithun et al. (the seed paper).

Every pixel ``i`` of the image is one bivariate Student's t component (eq:mul_t_dist) centred on
the pixel, the image is their mixture (eq:gen_smm) evaluated on the pixel grid, the error is
``S(I) - S(I*)`` (eq:smm_error) and the law ``v = -lambda L_smm^+ e`` (Gauss-Newton) with
``L_smm = -grad S^T L_x`` (eq:L_matrix_stack, eq:opti_flow_constr) at the desired image.

The paper leaves gaps (REFERENCES.md s. 1); ``SMMModel`` resolves each one explicitly:

1. ``delta`` is written with ``Sigma``; it is the Mahalanobis distance, with ``Sigma^-1``.
2. ``nu = 2 sigma / (sigma - 1)`` (eq:inten_to_dof, from eq:var_dof) is a valid dof (> 2) only
   for ``sigma > 1``, and raw 0..255 intensities make ``nu ~ 2`` everywhere. ``variance=
   "scaled"`` (default) maps the intensity to ``sigma_i = 1 + variance_gain I_i / 255`` (dark
   pixels near-Gaussian, bright ones heavy-tailed, ``nu >= 2 (1 + g) / g``, 3 for the default
   gain 2); ``"raw"`` takes ``sigma_i = I_i`` as the text says, floored at ``1 + 1e-3``.
   ``dof=nu`` fixes every component's dof instead (a study variant; 1e6 is the Gaussian limit).
3. The mixing proportions: ``weights="intensity"`` (default) ``pi_i ~ I_i`` (as PGM weights
   its Gaussians); ``"uniform"`` ``pi_i = 1/n``.
4. "Covariance proportional to intensity" needs a pixel bandwidth ``h``: ``Sigma_i = h^2 c_i I``
   with ``covariance="variance"`` (default) ``c_i = sigma_i`` (the same intensity-driven
   variance that sets the dof), or ``"intensity"`` ``c_i = max(I_i, 1) / 255`` (literal).
5. The univariate formula (eq:t-dist) and "tuning parameter mu" are slips; nothing uses them.
6. ``L_smm = -grad S^T L_x`` moves the components and holds the proportions' normaliser
   ``Z = sum_i w_i``, but the current image's ``Z`` changes as texture enters and leaves the
   view (23-31 % of the predicted change on ``camera`` and a photograph, tests/test_smm.py):
   the servo divides both mixtures by the desired image's ``Z(I*)`` (``normaliser="desired"``),
   so that ``L`` is the error's derivative; ``"own"`` is eq:gen_smm's per-image proportions.

``SMMModel.paper()`` reads the text as literally as a working model allows (uniform weights, raw
intensities as variances, covariance proportional to intensity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np

from smm_gym.camera import Camera
from smm_gym.controllers.direct_servo import DirectServo, Interaction
from smm_gym.controllers.features.base import (
    dense_interaction,
    image_gradient,
    interior_mask,
    to_grey_u8,
)
from smm_gym.controllers.features.smm_evaluators import LEVELS, ComponentBank, LowRankMixture
from smm_gym.controllers.laws.control_laws import make_law
from smm_gym.controllers.laws.schedules import CoarseToFine, FinerOnNoise, ScaleSchedule
from smm_gym.controllers.settings import tuned_record

WEIGHTS = ("intensity", "uniform")
#: The fine stage's default floor (px): components about a pixel wide (std 0.5-0.9 px), where
#: the mixture is nearly the grey levels themselves.
FINE_FLOOR = 0.5
VARIANCES = ("scaled", "raw")
COVARIANCES = ("variance", "intensity", "constant")
NORMALISERS = ("own", "own-exact", "desired")


@dataclass(frozen=True)
class SMMModel:
    """How grey levels map to Student's t components (the gap resolutions above)."""

    bandwidth: float = 2.0
    weights: str = "intensity"
    variance: str = "scaled"
    variance_gain: float = 2.0
    covariance: str = "variance"
    max_dof: float = 1e6
    dof: float | None = None

    def __post_init__(self) -> None:
        for name, allowed in (
            ("weights", WEIGHTS),
            ("variance", VARIANCES),
            ("covariance", COVARIANCES),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        for name in ("bandwidth", "variance_gain", "max_dof"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")
        if self.dof is not None and not (np.isfinite(self.dof) and 0 < self.dof <= self.max_dof):
            raise ValueError(
                f"dof must be None (nu from sigma) or in (0, {self.max_dof:g}], got {self.dof!r}"
            )

    @classmethod
    def paper(cls, bandwidth: float = 2.0) -> SMMModel:
        """The literal reading: uniform weights, sigma = I, Sigma proportional to I."""
        return cls(bandwidth=bandwidth, weights="uniform", variance="raw", covariance="intensity")

    def bank(self) -> ComponentBank:
        """Component parameters of every grey level 0..255."""
        g = np.arange(LEVELS, dtype=np.float64)
        if self.variance == "scaled":
            sigma = 1.0 + self.variance_gain * g / 255.0
        else:
            sigma = np.maximum(g, 1.0 + 1e-3)
        excess = sigma - 1.0
        dof = np.where(excess > 0, 2.0 * sigma / np.where(excess > 0, excess, 1.0), np.inf)
        dof = np.minimum(dof, self.max_dof) if self.dof is None else np.full(LEVELS, self.dof)
        if self.covariance == "variance":
            c = sigma
        elif self.covariance == "intensity":
            c = np.maximum(g, 1.0) / 255.0
        else:
            c = np.ones(LEVELS)
        weight = g if self.weights == "intensity" else np.ones(LEVELS)
        return ComponentBank(weight=weight, scale=self.bandwidth**2 * c, dof=dof)


@lru_cache(maxsize=16)
def _evaluator(
    model: SMMModel,
    shape: tuple[int, int],
    tolerance: float,
    single: bool,
    support_radius: float | None,
) -> LowRankMixture:
    """One evaluator per model and image shape, built once per process (its set-up is the
    bank factorization: 0.3 s at 100x100, about 2 s at 320x240)."""
    dtype = np.float32 if single else np.float64
    return LowRankMixture(
        model.bank(), shape, tolerance, dtype=dtype, support_radius=support_radius
    )


class SMMFeature:
    """``s = S(I)`` over the pixels inside ``border``, by the low-rank FFT evaluator.

    ``tolerance`` is the evaluator's relative bank tolerance (1e-7 reproduces the direct sum to
    about 1e-7); ``single`` evaluates in float32 (faster, about 1e-5 relative);
    ``support_radius`` (px) cuts the components' tails off (a model variant, for speed on
    large images). ``normaliser``: ``"own"`` divides each image's mixture by its own total
    weight ``Z(I)`` (eq:gen_smm's proportions ``w_i / Z``); ``"desired"`` divides every image's
    by the desired image's ``Z(I*)``, so that ``L = -grad S^T L_x`` (eq:L_matrix_stack, which
    moves the components and holds ``Z``) is the derivative of the error: with ``"own"`` the
    change of ``Z`` as texture enters and leaves the view is a term ``L`` omits.
    """

    def __init__(
        self,
        model: SMMModel = SMMModel(),
        border: int | None = None,
        tolerance: float = 1e-7,
        single: bool = False,
        support_radius: float | None = None,
        normaliser: str = "own",
    ) -> None:
        if normaliser not in NORMALISERS:
            raise ValueError(f"normaliser must be one of {NORMALISERS}, got {normaliser!r}")
        self.model, self.border, self.tolerance, self.single = model, border, tolerance, single
        self.support_radius, self.normaliser = support_radius, normaliser
        self._total: float | None = None
        interior_mask(Camera(1.0, 1.0, 0.0, 0.0, 64, 64), border)  # validates border early

    def setup(self, camera: Camera) -> None:
        self.camera = camera
        self.mask = interior_mask(camera, self.border)
        self.set_scale(self.model.bandwidth)

    def set_scale(self, bandwidth: float) -> None:
        """Change the bandwidth ``h`` (px), for coarse-to-fine schedules."""
        self.model = replace(self.model, bandwidth=float(bandwidth))
        self.evaluator = _evaluator(
            self.model, self.camera.shape, self.tolerance, self.single, self.support_radius
        )

    def set_desired(self, image: np.ndarray) -> None:
        """Take the desired image's total weight ``Z(I*)`` (``normaliser="desired"``)."""
        if self.normaliser == "desired":
            grey = to_grey_u8(image)
            self._total = float(self.model.bank().weight[grey].sum())
            if not self._total > 0:
                raise ValueError("the desired image has no pixel of non-zero weight (all black?)")

    def compute(self, image: np.ndarray) -> np.ndarray:
        values = self.evaluator.evaluate(to_grey_u8(image), self._reference())
        return values[self.mask].astype(np.float64)

    def interaction(self, image: np.ndarray, depth: float) -> np.ndarray:
        grey = to_grey_u8(image)
        du, dv = self.evaluator.gradient(grey, self._reference())
        L = dense_interaction(du, dv, self.camera, depth, self.mask)
        if self.normaliser == "own-exact":  # S = U / Z: add -S dZ/dr / Z
            bank = self.evaluator.bank
            gu, gv = image_gradient(grey.astype(np.float32))
            every = np.ones(grey.shape, bool)
            # dZ/dr = sum_i w'(I_i) dI_i/dr, dI_i/dr the photometric interaction row of pixel i
            slope = np.gradient(bank.weight)[grey].ravel()
            mass_rate = slope @ dense_interaction(gu, gv, self.camera, depth, every)
            values = self.evaluator.evaluate(grey)[self.mask]
            L -= np.outer(values, mass_rate) / float(bank.weight[grey].sum())
        return L

    def _reference(self) -> float | None:
        if self.normaliser == "desired" and self._total is None:
            raise RuntimeError("normaliser='desired' needs set_desired(desired image) first")
        return self._total


#: ``smm``'s shipped defaults of the parameters it was tuned on: its tuned configuration
#: (``smm-gym tune``, controllers/tuned/smm.json; docs/tuning.md).
TUNED = tuned_record("smm")["params"]
#: The values the SMM study's readings ran at (docs/smm-study.md), which its presets keep: the
#: default before the tuner (docs/tuning.md).
STUDY_POINT = {"gain": 30.0, "mu": 0.01, "bandwidth": 2.0}


def smm(
    gain: float = TUNED["gain"],
    law: str = TUNED["law"],
    interaction: str = TUNED["interaction"],
    current_depth: str | None = None,
    depth_prior: bool | None = None,
    bandwidth: float = TUNED["bandwidth"],
    weights: str = "intensity",
    variance: str = "scaled",
    variance_gain: float = 2.0,
    covariance: str = "variance",
    dof: float | None = None,
    border: int | None = None,
    tolerance: float = 1e-7,
    single: bool = False,
    support_radius: float | None = None,
    normaliser: str = "desired",
    mu: float = TUNED["mu"],
    mu_final: float = 0.01,
    mu_switch_iteration: int = 90,
    handback: float | None = None,
    coarse_to_fine: float | None = None,
    final_bandwidth: float | str | None = "auto",
    stall_damping: float = 1.0,
    floor_handback: bool = True,
    depth: str = "constant",
    name: str = "smm",
) -> DirectServo:
    """SMM visual servoing (seed paper, eq:gen_smm) at its tuned configuration ``TUNED``
    (docs/tuning.md); docs/smm-study.md gives the reasons and history of each default.

    - Feature: the image's Student's t mixture on the pixel grid (``SMMModel``: ``bandwidth``
      px, ``weights``, ``variance``, ``covariance``, ``dof``), both mixtures divided by
      ``Z(I*)`` (``normaliser="desired"``; ``"own"``: each by its own Z).
    - Law (``laws.make_law``): ``"adaptive-lm"`` (Nielsen's rule from ``mu``), ``"lm"``
      (``mu``, then ``mu_final`` after ``mu_switch_iteration``) or ``"gn"``; ``gain`` 1/s;
      ``handback``: back to constant-mu LM once the adaptive damping reaches it.
    - L (``Interaction``): ``interaction`` its mode; ``current_depth=None`` is
      ``"estimated"`` with ``"current"``, else ``"desired"``; ``depth_prior=None`` is on
      unless ``"desired"``; ``depth``: ``"constant"`` (Z*) or ``"map"``.
    - Scale: ``coarse_to_fine=h0`` (px) halves the bandwidth on stall down to ``bandwidth``;
      ``final_bandwidth`` (px; ``"auto"``: 0.5 px with the adaptive law) halves it each time
      the released law's damping reaches ``stall_damping``, handing back to constant-mu LM at
      that floor if ``floor_handback`` (``FinerOnNoise``).
    """
    model = SMMModel(
        bandwidth=bandwidth,
        weights=weights,
        variance=variance,
        variance_gain=variance_gain,
        covariance=covariance,
        dof=dof,
    )
    control = make_law(law, gain, mu, mu_final, mu_switch_iteration, handback)
    schedule = _bandwidth_schedule(
        law, bandwidth, coarse_to_fine, final_bandwidth, stall_damping, floor_handback
    )
    if isinstance(schedule, FinerOnNoise) and floor_handback:
        if not control.mu < stall_damping <= control.mu_max:
            raise ValueError(
                f"floor_handback hands back at stall_damping, which must be in (mu, mu_max] = "
                f"({control.mu:g}, {control.mu_max:g}], got {stall_damping!r}"
            )
    return DirectServo(
        name=name,
        feature=SMMFeature(model, border, tolerance, single, support_radius, normaliser),
        law=control,
        interaction=Interaction(
            interaction,
            current_depth=(
                ("estimated" if interaction == "current" and depth == "constant" else "desired")
                if current_depth is None
                else current_depth
            ),
            depth=depth,
            depth_prior=interaction != "desired" if depth_prior is None else depth_prior,
        ),
        schedule=schedule,
    )


def _bandwidth_schedule(
    law: str,
    bandwidth: float,
    coarse_to_fine: float | None,
    final_bandwidth: float | str | None,
    stall_damping: float,
    floor_handback: bool,
) -> ScaleSchedule | None:
    """The schedule of ``smm``'s bandwidth: coarse to fine, the fine stage, or none."""
    finite = isinstance(stall_damping, int | float) and math.isfinite(stall_damping)
    if not (finite and stall_damping > 0):
        raise ValueError(f"stall_damping must be a positive damping, got {stall_damping!r}")
    if final_bandwidth == "auto":
        auto = law == "adaptive-lm" and coarse_to_fine is None and bandwidth > FINE_FLOOR
        final_bandwidth = FINE_FLOOR if auto else None
    if final_bandwidth is None:
        return (
            None if coarse_to_fine is None else CoarseToFine("bandwidth", coarse_to_fine, bandwidth)
        )
    if not isinstance(final_bandwidth, int | float):
        raise ValueError(
            f"final_bandwidth must be 'auto', None or a bandwidth in px, got {final_bandwidth!r}"
        )
    if coarse_to_fine is not None:
        raise ValueError(
            "coarse_to_fine and final_bandwidth both schedule the bandwidth: pass "
            f"final_bandwidth=None with coarse_to_fine={coarse_to_fine!r}"
        )
    if law != "adaptive-lm":
        raise ValueError(
            f"final_bandwidth waits for the adaptive law's damping: it needs law='adaptive-lm', "
            f"got law={law!r}"
        )
    if not (math.isfinite(final_bandwidth) and 0 < final_bandwidth < bandwidth):
        raise ValueError(
            f"final_bandwidth must be in (0, bandwidth = {bandwidth:g}) px, got {final_bandwidth!r}"
        )
    return FinerOnNoise(
        "bandwidth", bandwidth, float(final_bandwidth), stall_damping, floor_handback
    )


#: The mixture and the fine stage the presets were measured with (smm-gym 0.3.0-0.3.1): each
#: image's own Z, no handback at the fine stage's floor, L at the mean image then at I* on
#: every env.
_V03 = {"normaliser": "own", "floor_handback": False, "interaction": "mean-then-desired"}
#: L at the desired image with the adaptive law: the study's base (docs/smm-study.md)
_DESIRED = {**_V03, "law": "adaptive-lm", "interaction": "desired", "final_bandwidth": None}
#: The default ``smm`` before the depth prior, under every reading measured before it
_BEFORE_PRIOR = {
    "interaction": "current-if-planar",
    "current_depth": "desired",
    "depth_prior": False,
}
#: Readings measured before the depth prior: name -> (overrides of ``_BEFORE_PRIOR``, summary).
_MEASURED_BEFORE_PRIOR: dict[str, tuple[dict[str, Any], str]] = {
    "lm": (
        {**_DESIRED, "law": "lm"},
        "smm before the study: constant-mu LM, L at I* (student-smm's teacher, smm-residual's "
        "base)",
    ),
    "lm-mean": (
        {**_V03, "law": "lm", "interaction": "mean"},
        "constant-mu LM, L at the mean image: smm without the adaptive law's memory (its "
        "action a function of the images alone: student-smm's teacher)",
    ),
    "desired": (_DESIRED, "smm with L at the desired image"),
    "current": ({**_DESIRED, "interaction": "current"}, "smm@desired, L at the current image"),
    "gn": ({**_DESIRED, "law": "gn"}, "smm@desired with Gauss-Newton"),
    "uniform": ({**_DESIRED, "weights": "uniform"}, "smm@desired with uniform weights"),
    "nu3": ({**_DESIRED, "dof": 3.0}, "smm@desired with every dof at 3 (heavy tails)"),
    "gauss": (
        {**_DESIRED, "dof": 1e6, "tolerance": 1e-4},  # the bank needs rank > 40 at 1e-7
        "smm@desired at the Gaussian limit (dof 1e6, bank tolerance 1e-4)",
    ),
    "h1": ({**_DESIRED, "bandwidth": 1.0}, "smm@desired, bandwidth 1 px"),
    "h4": ({**_DESIRED, "bandwidth": 4.0}, "smm@desired, bandwidth 4 px"),
    "h8": ({**_DESIRED, "bandwidth": 8.0}, "smm@desired, bandwidth 8 px"),
    "mean": (
        {**_V03, "law": "adaptive-lm", "interaction": "mean", "final_bandwidth": None},
        "smm with L at the mean image throughout (the default before the switch to L*)",
    ),
    "handback": (
        {
            **_V03,
            "law": "adaptive-lm",
            "interaction": "mean",
            "handback": 1.0,
            "final_bandwidth": None,
        },
        "smm@mean whose adaptive law hands back to constant-mu LM once the damping reaches 1",
    ),
    "single-scale": (
        {**_V03, "final_bandwidth": None},
        "smm without its fine stage: the bandwidth stays at 2 px (the default before it)",
    ),
    "fine1": (
        {**_V03, "final_bandwidth": 1.0},
        "smm whose fine stage stops at 1 px (2 -> 1 px; the default goes on to 0.5 px)",
    ),
    "iso": (
        {**_V03, "covariance": "constant", "dof": 3.0},
        "smm with one component shape for every pixel (Sigma = h^2 I, dof 3): a rank-1 bank",
    ),
    "0.3": (_V03, "smm of smm-gym 0.3.0: each image's own Z, no handback at the floor"),
    "own": (
        {"normaliser": "own", "interaction": "mean-then-desired"},
        "smm with each image's mixture divided by its own Z(I) (eq:gen_smm's proportions)",
    ),
    "own-exact": (
        {"normaliser": "own-exact", "interaction": "mean-then-desired"},
        "smm with each image's own Z(I) and the term -S dZ/Z in L (the density's exact L)",
    ),
    "at-current": (
        {"interaction": "current"},
        "smm with L at the current image throughout: with Z(I*) its exact Jacobian, the depth "
        "held at the desired one",
    ),
    "at-current-estimated": (
        {"interaction": "current", "current_depth": "estimated"},
        "smm@at-current with the plane's depth estimated online from the servo's motion "
        "(PlaneDepth) instead of Z*",
    ),
    "estimated": (
        {"current_depth": "estimated"},
        "smm whose mean interaction on the 6-DOF env takes the current image's L at the plane's "
        "depth estimated online",
    ),
    "mean-then-desired": (
        {"interaction": "mean-then-desired"},
        "an earlier default smm: L at the mean image, then at I*, on Planar3DoF too",
    ),
    "floor-stop": (
        {"floor_handback": False, "interaction": "mean-then-desired"},
        "smm whose fine stage stops at its floor instead of handing back to constant-mu LM",
    ),
    "c2f": (
        {**_DESIRED, "coarse_to_fine": 8.0},
        "smm@desired, bandwidth 8 px halved on stall down to 2",
    ),
    "without-depth-prior": (
        {},
        "the default smm before the depth prior: L at the current image on Planar3DoF, else "
        "at the mean then I*, at Z*",
    ),
}
#: Named readings of ``smm`` (docs/smm-study.md measures each): name -> (overrides, summary).
SMM_PRESETS: dict[str, tuple[dict[str, Any], str]] = {
    **{
        name: ({**_BEFORE_PRIOR, **overrides}, summary)
        for name, (overrides, summary) in _MEASURED_BEFORE_PRIOR.items()
    },
    "mean-depth-prior": (
        {**_BEFORE_PRIOR, "depth_prior": True},
        "smm@without-depth-prior with the depth prior: L at the mean then I*, at Z* (the "
        "default smm's configuration, at the study's point)",
    ),
    "at-current-depth-prior": (
        {"interaction": "current", "current_depth": "estimated", "depth_prior": True},
        "an earlier default smm: L at the current image at the plane's depth estimated "
        "online, with the depth prior",
    ),
}


def smm_preset(preset: str, /, **kwargs: Any) -> DirectServo:
    """``smm@<preset>``: the ``SMM_PRESETS`` reading ``preset`` at the study's
    ``STUDY_POINT``, with keyword overrides."""
    if preset not in SMM_PRESETS:
        raise ValueError(f"unknown SMM preset {preset!r}: expected one of {', '.join(SMM_PRESETS)}")
    return smm(**{**STUDY_POINT, **SMM_PRESETS[preset][0], "name": f"smm@{preset}", **kwargs})


def smm_paper(gain: float = 10.0, bandwidth: float = 2.0, **kwargs) -> DirectServo:
    """SMM with the literal reading of the paper (``SMMModel.paper()``) and its Gauss-Newton
    law ``v = -lambda L^+ e``."""
    paper = SMMModel.paper(bandwidth)
    fields = {
        "weights": paper.weights,
        "variance": paper.variance,
        "covariance": paper.covariance,
        "law": "gn",
        "interaction": "desired",
    }
    return smm(gain=gain, bandwidth=bandwidth, name="smm@paper", **{**fields, **kwargs})


def smm_fast(support_radius: float = 64.0, **kwargs) -> DirectServo:
    """SMM for large images: float32, bank tolerance 1e-4, components cut off at
    ``support_radius`` px, L at the desired image (no gradient per iteration); see
    benchmarks/smm_speed.py for its cost against the exact ``smm``."""
    options = {
        "interaction": "desired",
        "single": True,
        "tolerance": 1e-4,
        "support_radius": support_radius,
        "final_bandwidth": None,
        "name": "smm@fast",
    }
    return smm(**{**options, **kwargs})
