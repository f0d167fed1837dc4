"""Stage 2: poses and the spatial relations "on top of / in" and "next to".

Objects are oriented boxes: a centre, a rotation and a full extent along the
object's own axes. Relations are computed for whole arrays of objects at once
(rows against columns), so learning and reproduction share one definition.

Definitions (thresholds from :class:`~kfsem_csp.LearningConfig`):

* **A on B** (on top of, or in): A's centre, seen in B's frame, lies inside
  B's footprint (its x and y half-extents), and either A's bottom is within
  ``on_top_tolerance`` of B's top, or A's bottom lies between B's bottom
  (less the tolerance) and B's top while A's footprint is smaller than B's
  (A is inside B, like a fruit in a box).
* **A next to B**: neither is on the other, their vertical ranges overlap,
  and the horizontal gap between their world-aligned bounding rectangles is
  at most ``next_to_distance``.

Heights and world-aligned rectangles come from the rotated boxes' axis-aligned
bounds, so a tilted or yawed object is handled without special cases.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from .errors import ModelFileError

__all__ = [
    "world_half_extents",
    "footprint_gaps",
    "on_matrix",
    "next_to_matrix",
    "relation_matrix",
    "relative_pose",
    "compose_pose",
    "mean_pose",
]


def world_half_extents(orientations: np.ndarray, extents: np.ndarray) -> np.ndarray:
    """Half-extents (n, 3) of the world-axis-aligned boxes around oriented boxes."""
    matrices = Rotation.from_quat(orientations).as_matrix()  # (n, 3, 3)
    return np.einsum("nij,nj->ni", np.abs(matrices), extents / 2.0)


def _boxes(positions: np.ndarray, orientations: np.ndarray, extents: np.ndarray):
    half = world_half_extents(orientations, extents)
    return half, positions[:, 2] - half[:, 2], positions[:, 2] + half[:, 2]


def _near_pairs(positions: np.ndarray, half: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (into rows, cols) whose footprints may be within ``margin``.

    A k-d tree on the centres keeps relation masks of large scenes near
    linear in the number of objects: only boxes whose bounding circles come
    within the margin are examined exactly.
    """
    if rows.size == 0 or cols.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    reach = np.hypot(half[:, 0], half[:, 1])
    tree = cKDTree(positions[cols, :2])
    found = tree.query_ball_point(positions[rows, :2], r=reach[rows] + reach[cols].max() + margin)
    i = np.repeat(np.arange(rows.size), [len(hits) for hits in found])
    j = np.fromiter((k for hits in found for k in hits), dtype=np.int64, count=i.size)
    return i, j


def footprint_gaps(positions: np.ndarray, half: np.ndarray, a: np.ndarray,
                   b: np.ndarray) -> np.ndarray:
    """For object pairs (a[k], b[k]): the horizontal gap between their world rectangles."""
    gaps = np.maximum(0.0, np.abs(positions[a, :2] - positions[b, :2]) - (half[a, :2] + half[b, :2]))
    return np.hypot(gaps[:, 0], gaps[:, 1])


def _on_pairs(positions, orientations, extents, half, bottom, top, a: np.ndarray,
              b: np.ndarray, tolerance: float) -> np.ndarray:
    """For object pairs (a[k], b[k]): is a on or in b?"""
    to_local = Rotation.from_quat(orientations[b]).inv()
    local = to_local.apply(positions[a] - positions[b])
    inside = np.all(np.abs(local[:, :2]) <= extents[b, :2] / 2.0, axis=1)
    resting = np.abs(bottom[a] - top[b]) <= tolerance
    area = extents[:, 0] * extents[:, 1]
    contained = (bottom[a] >= bottom[b] - tolerance) & (bottom[a] < top[b]) & (area[a] < area[b])
    return inside & (resting | contained) & (a != b)


def on_matrix(positions: np.ndarray, orientations: np.ndarray, extents: np.ndarray,
              rows: np.ndarray, cols: np.ndarray, *, tolerance: float) -> np.ndarray:
    """(len(rows), len(cols)) boolean: is object ``rows[k]`` on or in ``cols[l]``?

    An object is never on itself.
    """
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    half, bottom, top = _boxes(positions, orientations, extents)
    mask = np.zeros((rows.size, cols.size), dtype=bool)
    i, j = _near_pairs(positions, half, rows, cols, 0.0)
    if i.size:
        mask[i, j] = _on_pairs(positions, orientations, extents, half, bottom, top,
                               rows[i], cols[j], tolerance)
    return mask


def next_to_matrix(positions: np.ndarray, orientations: np.ndarray, extents: np.ndarray,
                   rows: np.ndarray, cols: np.ndarray, *, distance: float,
                   tolerance: float) -> np.ndarray:
    """(len(rows), len(cols)) boolean: is object ``rows[k]`` next to ``cols[l]``?"""
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    half, bottom, top = _boxes(positions, orientations, extents)
    mask = np.zeros((rows.size, cols.size), dtype=bool)
    i, j = _near_pairs(positions, half, rows, cols, distance)
    if i.size == 0:
        return mask
    a, b = rows[i], cols[j]
    near = footprint_gaps(positions, half, a, b) <= distance
    overlap = (bottom[a] < top[b]) & (bottom[b] < top[a])
    boxes = (positions, orientations, extents, half, bottom, top)
    stacked = (_on_pairs(*boxes, a, b, tolerance) | _on_pairs(*boxes, b, a, tolerance))
    mask[i, j] = near & overlap & ~stacked & (a != b)
    return mask


def relation_matrix(relation: str, positions: np.ndarray, orientations: np.ndarray,
                    extents: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                    config) -> np.ndarray:
    """(len(rows), len(cols)) boolean for a task model's relation, rows its source.

    ``"on"``: ``rows[k]`` is on or in ``cols[l]``; ``"next_to"``: they are next
    to each other; ``"has"``: ``cols[l]`` is on or in ``rows[k]``. Thresholds
    come from ``config`` (a :class:`~kfsem_csp.LearningConfig`).
    """
    boxes = (positions, orientations, extents)
    if relation == "on":
        return on_matrix(*boxes, rows, cols, tolerance=config.on_top_tolerance)
    if relation == "has":
        return on_matrix(*boxes, cols, rows, tolerance=config.on_top_tolerance).T
    if relation == "next_to":
        return next_to_matrix(*boxes, rows, cols, distance=config.next_to_distance,
                              tolerance=config.on_top_tolerance)
    raise ModelFileError(f"unknown spatial relation {relation!r}; "
                         "expected 'on', 'next_to' or 'has'")


def relative_pose(frame_position: np.ndarray, frame_orientation: np.ndarray,
                  position: np.ndarray, orientation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A pose expressed in another pose's frame: ``frame^-1 * pose``."""
    to_frame = Rotation.from_quat(frame_orientation).inv()
    rel_position = to_frame.apply(np.asarray(position) - np.asarray(frame_position))
    rel_orientation = (to_frame * Rotation.from_quat(orientation)).as_quat()
    return rel_position, rel_orientation


def compose_pose(frame_position: np.ndarray, frame_orientation: np.ndarray,
                 rel_position: np.ndarray, rel_orientation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`relative_pose`: ``frame * relative``."""
    frame = Rotation.from_quat(frame_orientation)
    position = np.asarray(frame_position) + frame.apply(rel_position)
    orientation = (frame * Rotation.from_quat(rel_orientation)).as_quat()
    return position, orientation


def mean_pose(positions: np.ndarray, orientations: np.ndarray) -> dict:
    """Average poses: the mean position and Markley's quaternion mean.

    Returns the mean pose with its spread across the samples: the standard
    deviation of each position axis and the RMS angle (degrees) between each
    sample's orientation and the mean.
    """
    positions = np.asarray(positions, dtype=float)
    rotations = Rotation.from_quat(orientations)
    mean_rotation = rotations.mean()  # Markley et al. (2007)
    angles = (mean_rotation.inv() * rotations).magnitude()
    quaternion = mean_rotation.as_quat()
    if quaternion[3] < 0:  # one sign per rotation, so files compare equal
        quaternion = -quaternion
    return {
        "position": positions.mean(axis=0),
        "orientation": quaternion,
        "position_std": positions.std(axis=0),
        "angular_std_deg": float(np.degrees(np.sqrt(np.mean(angles ** 2)))),
    }
