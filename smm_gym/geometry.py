"""Rigid-body geometry: SE(3) exponential and logarithm, poses and pose errors.

Conventions (docs/architecture.md): a pose is a 4x4 float64 homogeneous matrix; ``wTc`` maps
camera-frame points to the world. A twist is ``(vx, vy, vz, wx, wy, wz)`` in m/s and rad/s,
expressed in the moving (camera) frame, so a camera moving with twist ``xi`` for ``dt`` seconds
goes from ``wTc`` to ``wTc @ se3_exp(xi * dt)``.

Rotation conversions go through ``scipy.spatial.transform.Rotation``, except the two theta-u maps
of the per-step hot loop (about 40 us a call in scipy for one matrix): ``so3_exp`` uses
``cv2.Rodrigues`` (1 us) and ``so3_log`` the closed form ``theta = atan2(|vee(R - R^T)| / 2,
(tr R - 1) / 2)``, accurate down to tiny angles (``cv2.Rodrigues`` rounds rotations below
1e-5 rad to zero), with scipy taking over near pi. Both are tested against scipy.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

Pose = NDArray[np.float64]

_SMALL_ANGLE = 1e-4  # rad; below it the closed forms are replaced by their Taylor series
_NEAR_PI = math.pi - 1e-3  # rad; above it so3_log hands over to scipy
_I3 = np.eye(3)
_I4 = np.eye(4)


def skew(w: ArrayLike) -> NDArray[np.float64]:
    """The 3x3 matrix ``[w]x`` with ``[w]x @ p == cross(w, p)``."""
    wx, wy, wz = np.asarray(w, dtype=np.float64)
    return np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])


def so3_exp(rotvec: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix of a theta-u vector (rad)."""
    return cv2.Rodrigues(np.asarray(rotvec, dtype=np.float64).reshape(3, 1))[0]


def so3_log(rotation: ArrayLike) -> NDArray[np.float64]:
    """Theta-u vector (rad, angle in [0, pi]) of a rotation matrix (orthonormal, det +1)."""
    R = np.asarray(rotation, dtype=np.float64)
    axis = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    sin_theta = math.sqrt(axis @ axis)
    cos_theta = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    theta = math.atan2(sin_theta, cos_theta)
    if theta > _NEAR_PI:  # the antisymmetric part vanishes: let scipy use the symmetric one
        return Rotation.from_matrix(R).as_rotvec()
    scale = 1.0 + theta * theta / 6.0 if sin_theta < _SMALL_ANGLE else theta / sin_theta
    return scale * axis


def se3_exp(twist: ArrayLike) -> Pose:
    """Homogeneous transform reached by moving with a constant body twist for unit time."""
    xi = np.asarray(twist, dtype=np.float64)
    v, w = xi[:3], xi[3:]
    theta = math.sqrt(w @ w)
    W = skew(w)
    if theta < _SMALL_ANGLE:
        a, b = 0.5 - theta**2 / 24.0, 1.0 / 6.0 - theta**2 / 120.0
    else:
        a = (1.0 - math.cos(theta)) / theta**2
        b = (theta - math.sin(theta)) / theta**3
    T = _I4.copy()
    T[:3, :3] = so3_exp(w)
    T[:3, 3] = v + a * (W @ v) + b * (W @ (W @ v))
    return T


def se3_log(pose: ArrayLike) -> NDArray[np.float64]:
    """Body twist ``xi`` with ``se3_exp(xi) == pose`` (rotation angle below pi)."""
    T = np.asarray(pose, dtype=np.float64)
    w = so3_log(T[:3, :3])
    theta = math.sqrt(w @ w)
    W = skew(w)
    if theta < _SMALL_ANGLE:
        c = 1.0 / 12.0 + theta**2 / 720.0
    else:
        c = 1.0 / theta**2 - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    v = (_I3 - 0.5 * W + c * (W @ W)) @ T[:3, 3]
    return np.concatenate([v, w])


def invert_pose(pose: ArrayLike) -> Pose:
    """Inverse of a rigid transform, ``[R^T, -R^T t]``."""
    T = np.asarray(pose, dtype=np.float64)
    inv = _I4.copy()
    inv[:3, :3] = T[:3, :3].T
    inv[:3, 3] = -(T[:3, 3] @ T[:3, :3])
    return inv


def make_pose(
    translation: ArrayLike = (0.0, 0.0, 0.0), rotvec: ArrayLike = (0.0, 0.0, 0.0)
) -> Pose:
    """Pose from a translation (m) and a theta-u rotation vector (rad)."""
    T = _I4.copy()
    T[:3, :3] = so3_exp(rotvec)
    T[:3, 3] = np.asarray(translation, dtype=np.float64)
    return T


def make_pose_euler(translation: ArrayLike, euler_deg: ArrayLike, sequence: str = "XYZ") -> Pose:
    """Pose from a translation (m) and Euler angles (deg).

    The default intrinsic ``"XYZ"`` sequence gives ``R = Rx(a) Ry(b) Rz(c)``, the
    parametrisation of the seed paper's Section 5.
    """
    T = _I4.copy()
    T[:3, :3] = Rotation.from_euler(sequence, euler_deg, degrees=True).as_matrix()
    T[:3, 3] = np.asarray(translation, dtype=np.float64)
    return T


def pose_error(current: ArrayLike, desired: ArrayLike) -> NDArray[np.float64]:
    """6-vector (t, theta-u) of the current pose relative to the desired one, in the desired frame.

    ``t`` (m) is the position of the current camera centre in the desired camera frame and
    ``theta-u`` (rad) the rotation ``dRc`` of the current frame relative to the desired one.
    """
    dTc = invert_pose(desired) @ np.asarray(current, dtype=np.float64)
    return np.concatenate([dTc[:3, 3], so3_log(dTc[:3, :3])])


def check_pose(pose: ArrayLike, name: str = "pose") -> Pose:
    """Return ``pose`` as a float64 4x4 rigid transform, or raise a ValueError naming it."""
    T = np.asarray(pose, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 homogeneous matrix, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name} must be finite, got {T.tolist()}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError(f"{name} rotation block must be orthonormal with det +1, got {R.tolist()}")
    if not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0)):
        raise ValueError(f"{name} last row must be (0, 0, 0, 1), got {T[3].tolist()}")
    return T


def look_at(position: np.ndarray, target: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Pose:
    """Camera pose at ``position`` whose optical axis points at ``target``, image x as close to
    world +x as possible (y down along world +y for a camera looking along +z)."""
    z = np.asarray(target, dtype=np.float64) - position
    length = np.linalg.norm(z)
    x = np.cross((0.0, 1.0, 0.0), z / length) if length > 0 else np.zeros(3)
    if not np.linalg.norm(x) > 1e-9:
        raise ValueError(
            f"look_at: the optical axis from {np.round(position, 6).tolist()} to "
            f"{np.round(target, 6).tolist()} is along world y (or zero): image x is undefined"
        )
    z /= length
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    pose[:3, 3] = position
    return pose
