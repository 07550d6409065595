"""Online estimate of the observed plane's depth from the servo's own motion and feature change.

A dense feature's interaction matrix is ``L = A zeta + B``, row by row: its translational
columns ``A_i`` (at unit inverse depth) scale with the inverse depth ``zeta_i`` of pixel ``i``,
its rotational ones ``B_i`` do not (eq:opti_flow_constr). A plane ``q . P = 1`` (camera frame,
m^-1) has the inverse depth ``zeta(x, y) = q . (x, y, 1)``, affine in the normalised
coordinates, so the feature change over a step of known twist ``(v, w)`` applied for ``dt`` s,

    (s_k+1 - s_k) / dt  ~=  diag(A_mean v) [x y 1] q  +  B_mean w,

is linear in ``q`` (``A_mean``, ``B_mean``: the mean of both images' matrices, the trapezoid
rule). ``PlaneDepth`` solves it by recursive least squares in information form, regularised
towards the desired depth's fronto-parallel plane ``q* = (0, 0, 1/Z*)``, and carries the
estimate and its information through every step's known motion ``T = exp(dt (v, w))``:
``q' = R^T q / (1 - q . t)`` (a point ``P = R P' + t``). This is the depth observer of feature
IBVS (De Luca, Oriolo and Robuffo Giordano, ICRA 2007) written for a dense feature and a plane.
"""

from __future__ import annotations

import numpy as np

from smm_gym.geometry import se3_exp


class PlaneDepth:
    """Inverse depth of the plane seen at the pixels of a dense feature's rows.

    ``prior_weight`` is the regularisation towards ``q*``, relative to the information
    gathered (its trace): the estimate moves from ``q*`` only as far as the motions observed
    so far determine it.
    """

    def __init__(self, prior_weight: float = 1e-3) -> None:
        if not (np.isfinite(prior_weight) and prior_weight > 0):
            raise ValueError(f"prior_weight must be positive, got {prior_weight!r}")
        self.prior_weight = prior_weight

    def reset(self, x: np.ndarray, y: np.ndarray, depth: float, dt: float) -> None:
        """Start from the fronto-parallel plane at ``depth`` (m), for feature rows at the
        normalised coordinates ``(x, y)`` and steps of ``dt`` s."""
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive step (s), got {dt!r}")
        self._basis = np.column_stack([x, y, np.ones_like(x)])
        self.prior = np.array([0.0, 0.0, 1.0 / depth])
        self.plane = self.prior.copy()
        self._information = np.zeros((3, 3))
        self._dt = dt
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def inverse_depth(self) -> np.ndarray:
        """``zeta_i`` (m^-1) of every feature row."""
        return self._basis @ self.plane

    def log_depth_ratio(self) -> float:
        """``log(Z / Z*)``: the estimated depth on the optical axis, ``Z = 1 / q_z``, against
        the desired one (2 1/2 D visual servoing's depth feature)."""
        return float(-np.log(self.plane[2] / self.prior[2]))

    def log_depth_rate(self) -> np.ndarray:
        """The rate of ``log(Z / Z*)`` per unit twist ``(v, w)`` (6,): the plane moves as
        ``dq/dt = -w x q + q (q . v)`` (``moved``), so the row is
        ``(-q_x, -q_y, -q_z, q_y / q_z, -q_x / q_z, 0)``."""
        qx, qy, qz = self.plane
        return np.array([-qx, -qy, -qz, qy / qz, -qx / qz, 0.0])

    def moved(self, twist: np.ndarray) -> None:
        """The camera moved with the 6-vector ``twist`` (m/s, rad/s) for ``dt``: carry the
        plane and its information into the new camera frame."""
        step = se3_exp(np.asarray(twist, dtype=np.float64) * self._dt)
        R, t = step[:3, :3], step[:3, 3]
        scale = 1.0 - self.plane @ t
        if not scale > 0:  # the step crossed the estimated plane: start again from q*
            self.plane, self._information = self.prior.copy(), np.zeros((3, 3))
            return
        jacobian = R.T / scale + np.outer(R.T @ self.plane, t) / scale**2
        inverse = np.linalg.inv(jacobian)
        self._information = inverse.T @ self._information @ inverse
        self.plane = R.T @ self.plane / scale

    def observe(
        self,
        features: np.ndarray,
        unit_translation: np.ndarray,
        rotation: np.ndarray,
        twist: np.ndarray | None,
    ) -> None:
        """Take the current image's features ``s`` (n,), ``A`` (n, 3) and ``B`` (n, 3), with
        the 6-vector ``twist`` applied since the last image (after ``moved``), or None when the
        last image's features are not comparable (the feature changed scale)."""
        last, self._last = self._last, (features, unit_translation, rotation)
        if last is None or twist is None:
            return
        v, w = np.asarray(twist[:3]), np.asarray(twist[3:])
        a_mean = 0.5 * (unit_translation + last[1])
        b_mean = 0.5 * (rotation + last[2])
        residual = (features - last[0]) / self._dt - b_mean @ w
        jacobian = (a_mean @ v)[:, None] * self._basis
        information = self._information + jacobian.T @ jacobian
        spread = np.trace(information)
        if not spread > 0:  # no translation yet: nothing to learn the depth from
            return
        prior = self.prior_weight * spread / 3.0
        plane = np.linalg.solve(
            information + prior * np.eye(3),
            self._information @ self.plane + jacobian.T @ residual + prior * self.prior,
        )
        if np.all(self._basis @ plane > 0):  # the plane in front of every pixel
            self.plane, self._information = plane, information

    def state(self) -> dict[str, float]:
        """The estimated depth on the optical axis (m)."""
        return {"estimated_depth": float(1.0 / self.plane[2])}
