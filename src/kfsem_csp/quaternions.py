"""Quaternion arithmetic in numpy, for the reproduction path only.

Quaternions are (x, y, z, w), the order scipy and ROS use, on the last axis of an array;
the leading axes broadcast as numpy's do. Every function first normalises its quaternions,
as ``scipy.spatial.transform.Rotation.from_quat`` does, and returns what the matching
``Rotation`` expression returns: ``as_matrix(q)`` is ``Rotation.from_quat(q).as_matrix()``,
``multiply(a, b)`` is ``(Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()`` (with
its sign: scipy does not make the result canonical) and ``apply(q, v)`` is
``Rotation.from_quat(q).apply(v)``, computed with scipy's expressions term for term, so that
a relation's bounds are decided alike. ``tests/test_quaternions.py`` holds them to scipy.

The project's guide says to use scipy's ``Rotation`` for quaternions rather than write them
again; issue 26's start-up target (``kfsem solve`` within 0.5 s of CPU in a fresh process)
overrides it for these few operations, which reproducing needs (the boxes of the spatial
relations, the targets of a workspace rule and of an objective, a target's matrix), and only
for them: ``import scipy.spatial.transform`` alone costs about 0.5 s, as it loads
scipy.spatial and with it scipy.sparse, scipy.linalg and scipy.special
(``docs/reproduction.md``, "Start-up"); imported inside a call instead, it would spend that
within the call's time limit. Learning (beyond the boxes, which it shares so that the
relations have one definition), Markley averaging (``Rotation.mean``), bag import, a scene's
frame transform and the pictures keep scipy's ``Rotation``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .records import quaternion_norms

__all__ = ["as_matrix", "multiply", "apply"]


def _floats(q: ArrayLike) -> np.ndarray:
    return np.asarray(q, dtype=float)


def _unit(q: ArrayLike) -> np.ndarray:
    """Quaternions (..., 4) divided by their lengths, as scipy divides them (the four squares
    summed in order); a zero quaternion is refused, as scipy refuses it."""
    q = _floats(q)
    norms = quaternion_norms(q)
    if not np.all(norms):
        raise ValueError("Found zero norm quaternions in `quat`.")
    return q / norms[..., None]


def as_matrix(q: ArrayLike) -> np.ndarray:
    """The rotation matrices (..., 3, 3) of quaternions (..., 4)."""
    x, y, z, w = np.moveaxis(_unit(q), -1, 0)
    # scipy's expressions, term for term, so that a relation's bounds are decided alike
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.stack([x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw),
                     2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw),
                     2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2],
                    axis=-1).reshape(*x.shape, 3, 3)


def multiply(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """The compositions ``a * b`` (``b`` first, then ``a``): scipy's Hamilton product of
    the unit quaternions, normalised again; its sign as it comes (not made canonical)."""
    px, py, pz, pw = np.moveaxis(_unit(a), -1, 0)
    qx, qy, qz, qw = np.moveaxis(_unit(b), -1, 0)
    return _unit(np.stack([pw * qx + qw * px + (py * qz - pz * qy),
                           pw * qy + qw * py + (pz * qx - px * qz),
                           pw * qz + qw * pz + (px * qy - py * qx),
                           pw * qw - px * qx - py * qy - pz * qz], axis=-1))


def apply(q: ArrayLike, v: ArrayLike) -> np.ndarray:
    """Vectors (..., 3) rotated by quaternions (..., 4): by their matrices, as scipy does."""
    return np.einsum("...ij,...j->...i", as_matrix(q), _floats(v))
