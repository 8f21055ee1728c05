"""Quaternions in one convention: (w, x, y, z), scalar first, Hamilton product, active rotation.

A quaternion ``q`` maps a vector from the device frame to the global frame: ``v_g = q * v_d * q^-1``.
SciPy's :class:`~scipy.spatial.transform.Rotation` stores (x, y, z, w); we convert at this module's boundary
only (:func:`to_scipy`, :func:`from_scipy`), so no other module ever reorders quaternion components.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # imported where used: SciPy's import takes a second the command line's parser need not wait
    from scipy.spatial.transform import Rotation


def to_scipy(q_wxyz: np.ndarray) -> Rotation:
    """(..., 4) quaternions (w, x, y, z) to a SciPy ``Rotation``."""
    from scipy.spatial.transform import Rotation

    q = np.asarray(q_wxyz, dtype=np.float64)
    return Rotation.from_quat(q[..., [1, 2, 3, 0]].reshape(-1, 4))


def from_scipy(rot: Rotation) -> np.ndarray:
    """A SciPy ``Rotation`` to (N, 4) quaternions (w, x, y, z) with non-negative w."""
    xyzw = rot.as_quat()
    q = np.atleast_2d(xyzw)[:, [3, 0, 1, 2]]
    return canonical(q)


def canonical(q: np.ndarray) -> np.ndarray:
    """Sign-fix quaternions so that w >= 0 (q and -q are the same rotation)."""
    q = np.asarray(q, dtype=np.float64)
    return np.where(q[..., :1] < 0, -q, q)


def normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of (..., 4) quaternions, broadcast over leading axes."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def conjugate(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate (..., 3) vectors by (..., 4) unit quaternions (w, x, y, z); vectorised, no SciPy round trip."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) -> (..., 3, 3) rotation matrices."""
    q = normalize(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Quaternions for rotations of ``angle`` [rad] about unit ``axis`` (broadcast)."""
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)[..., None]
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], axis=-1)


def yaw_quaternion(yaw: np.ndarray) -> np.ndarray:
    """Rotations about the global z axis by ``yaw`` [rad]."""
    yaw = np.asarray(yaw, dtype=np.float64)
    z = np.zeros_like(yaw)
    return np.stack([np.cos(yaw / 2), z, z, np.sin(yaw / 2)], axis=-1)


def rotate_xy(v: np.ndarray, angle: np.ndarray | float, axis: int = -1) -> np.ndarray:
    """Rotate planar vectors by ``angle`` [rad] about the global z axis (counter-clockwise seen from above).

    ``v`` holds the (x, y) components along ``axis`` (size 2 there); ``angle`` broadcasts against ``v`` without
    that axis, so one angle per window, per frame or for all works alike. The rotation is computed in ``v``'s
    floating dtype (float32 features stay float32), as ``[c x - s y, s x + c y]``.
    """
    v = np.asarray(v)
    dtype = v.dtype if np.issubdtype(v.dtype, np.floating) else np.dtype(np.float64)
    if v.shape[axis] != 2:
        raise ValueError(f"rotate_xy needs 2 components along axis {axis}, got shape {v.shape}")
    angle = np.asarray(angle, dtype=np.float64)
    c = np.cos(angle).astype(dtype)
    s = np.sin(angle).astype(dtype)
    x = np.take(v, 0, axis=axis).astype(dtype, copy=False)
    y = np.take(v, 1, axis=axis).astype(dtype, copy=False)
    return np.stack([c * x - s * y, s * x + c * y], axis=axis)


def yaw_of(q: np.ndarray) -> np.ndarray:
    """Heading [rad] of the device x axis projected on the horizontal plane (z-up global frame).

    Uses the rotated x axis rather than an Euler decomposition, so it is defined for any tilt except
    x pointing straight up or down.
    """
    x_g = rotate(q, np.array([1.0, 0.0, 0.0]))
    return np.arctan2(x_g[..., 1], x_g[..., 0])


def swing_yaw(q: np.ndarray) -> np.ndarray:
    """Yaw [rad] of the rotation's z-twist (swing-twist decomposition about global z).

    Unlike :func:`yaw_of` it is well defined whatever the device's tilt, which is what a start alignment
    needs: q = twist_z(yaw) * swing, with swing moving no vector's heading on average.
    """
    q = np.asarray(q, dtype=np.float64)
    return 2.0 * np.arctan2(q[..., 3], q[..., 0])


def rotvec_quaternion(rv: np.ndarray) -> np.ndarray:
    """(N, 3) rotation vectors -> (N, 4) quaternions, vectorised and exact near zero."""
    rv = np.asarray(rv, dtype=np.float64)
    ang = np.linalg.norm(rv, axis=-1, keepdims=True)
    sinc = np.where(ang > 1e-12, np.sin(ang / 2) / np.where(ang > 1e-12, ang, 1.0), 0.5)
    return np.concatenate([np.cos(ang / 2), rv * sinc], axis=-1)


def quaternion_rotvec(q: np.ndarray) -> np.ndarray:
    """(N, 4) -> (N, 3) rotation vectors (shortest rotation)."""
    q = canonical(q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    ang = 2 * np.arctan2(s, q[..., :1])
    return q[..., 1:] * np.where(s > 1e-12, ang / np.where(s > 1e-12, s, 1.0), 2.0)
