"""Quaternion helpers (xyzw, as PyBullet and Foxglove write them)."""

from __future__ import annotations

import numpy as np


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b for (..., 4) xyzw arrays."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, float), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    q = np.array(q, dtype=float)
    q[..., :3] *= -1.0
    return q


def canonical(q: np.ndarray) -> np.ndarray:
    """q or -q, whichever has qw >= 0 (one code per rotation), normalised."""
    q = np.asarray(q, float) / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0.0, -q, q)


def effect(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """The 7-D effect: world-frame translation of the centroid and the relative rotation.

    ``start``/``end`` are [x, y, z, qx, qy, qz, qw]; the rotation is
    q_end * q_start^-1 (applied in the world frame), canonicalised to qw >= 0.
    """
    d = np.asarray(end[:3], float) - np.asarray(start[:3], float)
    q = canonical(quat_mul(end[3:], quat_conj(start[3:])))
    return np.concatenate([d, q])
