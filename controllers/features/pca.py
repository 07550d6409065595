"""PCA photometric servoing (Marchand, RA-L 2019; ViSP ``vpLuminancePCA``).

The features are the projections ``s = U_k^T (I - m)`` of the interior grey levels on the
``components`` leading principal directions ``U_k`` of views rendered around the desired pose
(``controllers.luminance_mapping``, ``L_s = U_k^T L_I``). The views are learned at reset from
the env's own renderer (``info["render_view"]``, which ``smm_gym.evaluation.harness`` adds) and
cached per scene: the desired image and pose, one sampled view (two scenes that look the same
from the goal but not around it get two bases), the camera, depth, axes and sampling
parameters. The basis is a function of the scene alone, never of the episodes before.

Sampling, ViSP's ``photometricMappingVisualServoing`` example expressed in the desired
camera's frame and its view's footprint ``(F_w, F_h) = Z* (w / fx, h / fy)``: the camera centre
uniform in ``+-spread F_w``, ``+-spread F_h`` and ``[0, spread Z* / 2]`` farther, looking at a
point uniform in ``+-spread F_w``, ``+-spread F_h`` on the plane at ``Z*``, rolled uniformly in
``+-roll_deg`` (ViSP: spread 1/8 within 7 %, roll 10 deg, 2000 views; the default spread here
is 1/4, docs/controllers.md); the motion along the env's fixed axes is then removed
(``se3_log``, zeroed, ``se3_exp``).
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from typing import Any

import numpy as np

from smm_gym.camera import Camera
from smm_gym.controllers.direct_servo import DirectServo, Interaction, read_reset_info
from smm_gym.controllers.features.luminance_mapping import ProjectedLuminance
from smm_gym.controllers.laws.control_laws import make_law
from smm_gym.envs.servo_env import TWIST_AXES
from smm_gym.geometry import Pose, look_at, se3_exp, se3_log, so3_exp

#: learned bases kept per process (scene key -> (basis, mean, explained variance ratio)), each
#: of ``max(CACHED_COMPONENTS, components)`` components, truncated to a controller's count: a
#: study of the component count, and a tuning worker's rotation of scenes and envs (42 keys
#: on the tune split), learns each scene's views once
_CACHE: OrderedDict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = OrderedDict()
_CACHE_SIZE = 48
CACHED_COMPONENTS = 128


def view_offsets(
    camera: Camera,
    depth: float,
    axes: tuple[str, ...],
    count: int,
    spread: float,
    roll_deg: float,
    rng: np.random.Generator,
) -> list[Pose]:
    """``count`` sampled poses (4x4) of the camera in the desired camera frame (module doc)."""
    footprint = depth * np.array([camera.width / camera.fx, camera.height / camera.fy])
    free = np.isin(TWIST_AXES, axes)
    offsets = []
    for _ in range(count):
        centre = np.append(
            rng.uniform(-1, 1, 2) * spread * footprint, -rng.uniform(0, 0.5) * spread * depth
        )
        target = np.append(rng.uniform(-1, 1, 2) * spread * footprint, depth)
        roll = so3_exp((0.0, 0.0, np.radians(rng.uniform(-roll_deg, roll_deg))))
        pose = look_at(centre, target)
        pose[:3, :3] = pose[:3, :3] @ roll
        offsets.append(se3_exp(np.where(free, se3_log(pose), 0.0)))
    return offsets


def learn_pca(
    images: np.ndarray, components: int, required: int | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(U_k^T (k, n), mean (n,), explained variance ratio (k,))`` of ``images`` (N, n), one
    flattened view per row, from the eigen-decomposition of the (N, N) Gram matrix of the
    centred views (N << n). The first ``required`` (default: all) directions must carry
    variance; the later ones that carry none are zero rows."""
    count, n = images.shape
    if not 1 <= components < min(count, n):
        raise ValueError(
            f"components must be in [1, {min(count, n) - 1}] for {count} views of {n} pixels, "
            f"got {components!r}"
        )
    mean = images.mean(axis=0)
    centred = (images - mean).astype(np.float32)
    gram = (centred @ centred.T).astype(np.float64)
    eigenvalues, eigenvectors = np.linalg.eigh(gram)
    order = np.argsort(eigenvalues)[::-1][:components]
    values = np.maximum(eigenvalues[order], 0.0)
    check_spanned(values, components if required is None else required)
    scale = np.sqrt(np.where(values > 0, values, np.inf))
    basis = (centred.T.astype(np.float64) @ eigenvectors[:, order]) / scale
    return basis.T, mean, values / max(np.trace(gram), 1e-300)


def check_spanned(variances: np.ndarray, components: int) -> None:
    """Raise unless the first ``components`` directions carry variance."""
    if variances[components - 1] <= 0:
        raise ValueError(f"the views span fewer than {components} dimensions: lower components")


class PCAFeature(ProjectedLuminance):
    """Projections of the interior grey levels on a learned principal basis (``set_basis``)."""


class PCAServo(DirectServo):
    """A ``DirectServo`` on ``PCAFeature`` whose basis is learned at each reset from
    ``samples`` views rendered around the desired pose (cached per scene)."""

    def __init__(
        self,
        components: int,
        samples: int,
        spread: float,
        roll_deg: float,
        seed: int,
        border: int | None,
        **servo: Any,
    ) -> None:
        for label, value, low in (("components", components, 1), ("samples", samples, 2)):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{label} must be an integer >= {low}, got {value!r}")
        if components >= samples:
            raise ValueError(f"components ({components}) must be fewer than samples ({samples})")
        if not (isinstance(spread, int | float) and 0 < spread <= 1):
            raise ValueError(f"spread must be in (0, 1] (fraction of the view), got {spread!r}")
        if not (isinstance(roll_deg, int | float) and 0 <= roll_deg <= 180):
            raise ValueError(f"roll_deg must be in [0, 180] deg, got {roll_deg!r}")
        super().__init__(feature=PCAFeature(border), **servo)
        self.components, self.samples, self.spread = components, samples, float(spread)
        self.roll_deg, self.seed = float(roll_deg), seed
        self.explained_variance = np.zeros(0)

    def reset(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        camera, depth, _, _ = read_reset_info(self.name, info)
        for key in ("render_view", "desired_camera_pose"):
            if key not in info:
                raise ValueError(
                    f"{self.name}: learning the basis needs info[{key!r}] at reset "
                    "(smm_gym.evaluation.harness.run_episode adds render_view; in your own loop "
                    "set info['render_view'] = env.unwrapped.render_view)"
                )
        desired = observation.get("desired_image") if isinstance(observation, dict) else None
        if desired is None:
            raise ValueError(f"{self.name}: the observation at reset must hold 'desired_image'")
        self.feature.setup(camera)
        key = self._scene_key(desired, camera, depth, info)
        if key not in _CACHE:
            _CACHE[key] = self._learn(camera, depth, info)
            while len(_CACHE) > _CACHE_SIZE:
                _CACHE.popitem(last=False)
        _CACHE.move_to_end(key)
        basis, mean, explained = _CACHE[key]
        check_spanned(explained, self.components)
        self.explained_variance = explained[: self.components]
        self.feature.set_basis(basis[: self.components], mean)
        super().reset(observation, info)

    def _learn(self, camera: Camera, depth: float, info: dict[str, Any]):
        """The basis of ``samples`` views; poses the env cannot render (an arm's unreachable
        poses) are skipped and drawn again, up to five draws per view."""
        rng = np.random.default_rng(self.seed)
        axes = tuple(info["twist_axes"])
        wTd = np.asarray(info["desired_camera_pose"], dtype=np.float64)
        views: list[np.ndarray] = []
        for _ in range(5):
            for offset in view_offsets(
                camera, depth, axes, self.samples - len(views), self.spread, self.roll_deg, rng
            ):
                try:
                    views.append(self.feature.pixels(info["render_view"](wTd @ offset)))
                except ValueError:
                    continue
            if len(views) == self.samples:
                return learn_pca(np.stack(views), self._learned_components(), 1)
        raise ValueError(
            f"{self.name}: only {len(views)} of {self.samples} sampled views could be rendered "
            "(lower spread)"
        )

    def _learned_components(self) -> int:
        """The components learned and cached, of which this controller keeps its first."""
        return min(max(CACHED_COMPONENTS, self.components), self.samples - 1)

    def _scene_key(
        self, desired: np.ndarray, camera: Camera, depth: float, info: dict[str, Any]
    ) -> str:
        axes = tuple(info["twist_axes"])
        wTd = np.asarray(info["desired_camera_pose"], dtype=np.float64)
        digest = hashlib.blake2b(np.ascontiguousarray(desired).tobytes(), digest_size=16)
        digest.update(np.ascontiguousarray(wTd).tobytes())
        probe = view_offsets(
            camera, depth, axes, 1, self.spread, self.roll_deg, np.random.default_rng(self.seed)
        )[0]
        try:
            digest.update(np.ascontiguousarray(info["render_view"](wTd @ probe)).tobytes())
        except ValueError:  # a pose the arm cannot reach: the other parts tell the scene
            digest.update(b"unreachable")
        parameters = (camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height)
        learned = self._learned_components()
        settings = (depth, axes, learned, self.samples, self.spread, self.roll_deg)
        digest.update(repr((parameters, settings, self.seed, self.feature.border)).encode())
        return digest.hexdigest()


def pca(
    components: int = 32,
    samples: int = 2000,
    spread: float = 0.25,
    roll_deg: float = 10.0,
    seed: int = 17,
    gain: float = 5.0,
    mu: float = 0.01,
    mu_final: float = 1e-4,
    mu_switch_iteration: int = 50,
    interaction: str = "current",
    border: int | None = None,
    law: str = "adaptive-lm",
    depth: str = "constant",
    name: str = "pca",
) -> PCAServo:
    """PCA VS on 32 components learned from 2000 views (ViSP's sampler, module doc, at twice
    its spread: views up to a quarter of the footprint away), gain 5/s, ``L`` at the current
    image, the suite's adaptive Levenberg-Marquardt law from mu 0.01; ``spread=0.125,
    law="lm"`` is ViSP's example (mu 0.01, then 1e-4 after 50 iterations). ``law`` as
    ``controllers.laws.make_law``, ``depth`` (``"constant"`` Z* or ``"map"``) as
    ``DirectServo``'s."""
    return PCAServo(
        components,
        samples,
        spread,
        roll_deg,
        seed,
        border,
        name=name,
        law=make_law(law, gain, mu, mu_final, mu_switch_iteration),
        interaction=Interaction(interaction, depth=depth),
    )
