"""Batched pose arithmetic of the env step, compiled with numba: one loop per pose, so that a
batch of N poses gives, row for row, exactly what N separate calls give.

Conventions as ``smm_gym.geometry`` (4x4 poses ``wTc``, body twists ``(v, w)`` in the camera
frame, theta-u rotation errors); the functions there stay the reference they are tested against.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_SMALL_ANGLE = 1e-4  # rad: below it the closed forms give way to their Taylor series
_NEAR_PI = math.pi - 1e-3  # rad: above it the rotation axis comes from the symmetric part
_DEGREES = 180.0 / math.pi


@numba.njit(cache=True, nogil=True)
def integrate(poses: np.ndarray, twists: np.ndarray, out: np.ndarray) -> None:
    """``out[n] = poses[n] @ se3_exp(twists[n])`` (twists (N, 6) already multiplied by dt)."""
    for n in range(poses.shape[0]):
        vx, vy, vz = twists[n, 0], twists[n, 1], twists[n, 2]
        wx, wy, wz = twists[n, 3], twists[n, 4], twists[n, 5]
        theta2 = wx * wx + wy * wy + wz * wz
        theta = math.sqrt(theta2)
        if theta < _SMALL_ANGLE:
            a = 1.0 - theta2 / 6.0
            b = 0.5 - theta2 / 24.0
            c = 1.0 / 6.0 - theta2 / 120.0
        else:
            a = math.sin(theta) / theta
            b = (1.0 - math.cos(theta)) / theta2
            c = (theta - math.sin(theta)) / (theta2 * theta)
        # R = I + a [w]x + b [w]x^2, t = v + b w x v + c w x (w x v)
        r00, r01, r02 = 1.0 - b * (wy * wy + wz * wz), b * wx * wy - a * wz, b * wx * wz + a * wy
        r10, r11, r12 = b * wx * wy + a * wz, 1.0 - b * (wx * wx + wz * wz), b * wy * wz - a * wx
        r20, r21, r22 = b * wx * wz - a * wy, b * wy * wz + a * wx, 1.0 - b * (wx * wx + wy * wy)
        cx, cy, cz = wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx
        dx, dy, dz = wy * cz - wz * cy, wz * cx - wx * cz, wx * cy - wy * cx
        tx, ty, tz = vx + b * cx + c * dx, vy + b * cy + c * dy, vz + b * cz + c * dz
        P = poses[n]
        for i in range(3):
            p0, p1, p2 = P[i, 0], P[i, 1], P[i, 2]
            out[n, i, 0] = p0 * r00 + p1 * r10 + p2 * r20
            out[n, i, 1] = p0 * r01 + p1 * r11 + p2 * r21
            out[n, i, 2] = p0 * r02 + p1 * r12 + p2 * r22
            out[n, i, 3] = p0 * tx + p1 * ty + p2 * tz + P[i, 3]
        out[n, 3, 0], out[n, 3, 1], out[n, 3, 2], out[n, 3, 3] = 0.0, 0.0, 0.0, 1.0


@numba.njit(cache=True, nogil=True)
def pose_errors(poses: np.ndarray, desired: np.ndarray, out: np.ndarray) -> None:
    """``out[n] = (t, theta-u, |t|, |theta-u| in deg)`` (N, 8) of each pose relative to its
    desired pose, in the desired frame (``geometry.pose_error``)."""
    for n in range(poses.shape[0]):
        C, D = poses[n], desired[n]
        R = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                R[i, j] = D[0, i] * C[0, j] + D[1, i] * C[1, j] + D[2, i] * C[2, j]
        d0, d1, d2 = C[0, 3] - D[0, 3], C[1, 3] - D[1, 3], C[2, 3] - D[2, 3]
        t0 = D[0, 0] * d0 + D[1, 0] * d1 + D[2, 0] * d2
        t1 = D[0, 1] * d0 + D[1, 1] * d1 + D[2, 1] * d2
        t2 = D[0, 2] * d0 + D[1, 2] * d1 + D[2, 2] * d2
        u0, u1, u2 = _so3_log(R)
        out[n, 0], out[n, 1], out[n, 2], out[n, 3], out[n, 4], out[n, 5] = t0, t1, t2, u0, u1, u2
        out[n, 6] = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        out[n, 7] = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2) * _DEGREES


@numba.njit(cache=True, nogil=True, inline="always")
def _so3_log(R: np.ndarray) -> tuple[float, float, float]:
    """Theta-u vector of a rotation matrix (angle in [0, pi])."""
    a0 = 0.5 * (R[2, 1] - R[1, 2])
    a1 = 0.5 * (R[0, 2] - R[2, 0])
    a2 = 0.5 * (R[1, 0] - R[0, 1])
    sin_theta = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    cos_theta = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    theta = math.atan2(sin_theta, cos_theta)
    if theta > _NEAR_PI:
        # near pi: the axis from the largest diagonal of (R + I) / 2 = u u^T (1 - cos) + cos I
        k = 0
        if R[1, 1] > R[k, k]:
            k = 1
        if R[2, 2] > R[k, k]:
            k = 2
        one_minus = 1.0 - cos_theta
        axis = np.empty(3)
        axis[k] = math.sqrt(max((R[k, k] - cos_theta) / one_minus, 0.0))
        for i in range(3):
            if i != k:
                axis[i] = 0.5 * (R[i, k] + R[k, i]) / (one_minus * axis[k])
        # the sign: the antisymmetric part is sin(theta) u
        if axis[0] * a0 + axis[1] * a1 + axis[2] * a2 < 0.0:
            theta = -theta
        return theta * axis[0], theta * axis[1], theta * axis[2]
    scale = 1.0 + theta * theta / 6.0 if sin_theta < _SMALL_ANGLE else theta / sin_theta
    return scale * a0, scale * a1, scale * a2


@numba.njit(cache=True, nogil=True)
def visible_counts(
    points: np.ndarray, bounds: np.ndarray, poses: np.ndarray, out: np.ndarray
) -> None:
    """``out[n]``: how many world points (P, 3) camera pose ``poses[n]`` sees, a point being
    seen when its camera-frame ``X = R^T (P - t)`` satisfies ``bounds @ X >= 0`` (5 x 3)."""
    for n in range(poses.shape[0]):
        T = poses[n]
        count = 0
        for p in range(points.shape[0]):
            d0, d1, d2 = points[p, 0] - T[0, 3], points[p, 1] - T[1, 3], points[p, 2] - T[2, 3]
            x = T[0, 0] * d0 + T[1, 0] * d1 + T[2, 0] * d2
            y = T[0, 1] * d0 + T[1, 1] * d1 + T[2, 1] * d2
            z = T[0, 2] * d0 + T[1, 2] * d1 + T[2, 2] * d2
            seen = True
            for b in range(bounds.shape[0]):
                if bounds[b, 0] * x + bounds[b, 1] * y + bounds[b, 2] * z < 0.0:
                    seen = False
                    break
            if seen:
                count += 1
        out[n] = count


@numba.njit(cache=True, nogil=True)
def plane_homographies(
    poses: np.ndarray,
    plane_pose: np.ndarray,
    texture_from_plane: np.ndarray,
    K_inv: np.ndarray,
    out: np.ndarray,
    front: np.ndarray,
) -> None:
    """``out[n]`` (3, 3): the homography from image pixels of camera ``poses[n]`` to texture
    pixels of the plane ``plane_pose`` (``A inv([r1 r2 t]) K^-1`` with ``cTp = inv(wTc) wTp``);
    ``front[n]`` False (and ``out[n]`` unset) when the camera is behind or in the plane."""
    for n in range(poses.shape[0]):
        T, P = poses[n], plane_pose
        cTp = np.empty((3, 4))
        for j in range(4):  # R^T (P - t): the plane's axes and origin in the camera frame
            s0, s1, s2 = P[0, j], P[1, j], P[2, j]
            if j == 3:
                s0, s1, s2 = s0 - T[0, 3], s1 - T[1, 3], s2 - T[2, 3]
            for i in range(3):
                cTp[i, j] = T[0, i] * s0 + T[1, i] * s1 + T[2, i] * s2
        if cTp[0, 2] * cTp[0, 3] + cTp[1, 2] * cTp[1, 3] + cTp[2, 2] * cTp[2, 3] <= 0.0:
            front[n] = False
            continue
        front[n] = True
        a, b, c = cTp[0, 0], cTp[0, 1], cTp[0, 3]
        d, e, f = cTp[1, 0], cTp[1, 1], cTp[1, 3]
        g, h, i = cTp[2, 0], cTp[2, 1], cTp[2, 3]
        det = a * (e * i - f * h) + d * (c * h - b * i) + g * (b * f - c * e)
        inv = np.empty((3, 3))
        inv[0, 0], inv[0, 1], inv[0, 2] = e * i - f * h, c * h - b * i, b * f - c * e
        inv[1, 0], inv[1, 1], inv[1, 2] = f * g - d * i, a * i - c * g, c * d - a * f
        inv[2, 0], inv[2, 1], inv[2, 2] = d * h - e * g, b * g - a * h, a * e - b * d
        left = np.empty((3, 3))
        for r in range(3):
            for k in range(3):
                left[r, k] = (
                    texture_from_plane[r, 0] * inv[0, k]
                    + texture_from_plane[r, 1] * inv[1, k]
                    + texture_from_plane[r, 2] * inv[2, k]
                ) / det
        for r in range(3):
            for k in range(3):
                out[n, r, k] = (
                    left[r, 0] * K_inv[0, k] + left[r, 1] * K_inv[1, k] + left[r, 2] * K_inv[2, k]
                )
