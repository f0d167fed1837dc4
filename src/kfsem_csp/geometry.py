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
from scipy.spatial.transform import Rotation

__all__ = [
    "world_half_extents",
    "on_matrix",
    "next_to_matrix",
    "relative_pose",
    "compose_pose",
    "mean_pose",
]


def world_half_extents(orientations: np.ndarray, extents: np.ndarray) -> np.ndarray:
    """Half-extents (n, 3) of the world-axis-aligned boxes around oriented boxes."""
    matrices = Rotation.from_quat(orientations).as_matrix()  # (n, 3, 3)
    return np.einsum("nij,nj->ni", np.abs(matrices), extents / 2.0)


def _inside_footprint(points: np.ndarray, positions: np.ndarray, orientations: np.ndarray,
                      extents: np.ndarray) -> np.ndarray:
    """(k, l): does point k lie inside the footprint of box l (in l's frame)?"""
    to_local = Rotation.from_quat(orientations).inv().as_matrix()  # (l, 3, 3)
    offsets = points[:, None, :] - positions[None, :, :]  # (k, l, 3)
    local = np.einsum("lij,klj->kli", to_local, offsets)
    half = extents[None, :, :2] / 2.0
    return np.all(np.abs(local[..., :2]) <= half, axis=-1)


def on_matrix(positions: np.ndarray, orientations: np.ndarray, extents: np.ndarray,
              rows: np.ndarray, cols: np.ndarray, *, tolerance: float) -> np.ndarray:
    """(len(rows), len(cols)) boolean: is object ``rows[k]`` on or in ``cols[l]``?

    An object is never on itself.
    """
    rows, cols = np.asarray(rows, dtype=int), np.asarray(cols, dtype=int)
    half = world_half_extents(orientations, extents)
    bottom = positions[:, 2] - half[:, 2]
    top = positions[:, 2] + half[:, 2]
    area = extents[:, 0] * extents[:, 1]
    inside = _inside_footprint(positions[rows], positions[cols], orientations[cols], extents[cols])
    b_a, t_b = bottom[rows][:, None], top[cols][None, :]
    resting = np.abs(b_a - t_b) <= tolerance
    contained = ((b_a >= bottom[cols][None, :] - tolerance) & (b_a < t_b)
                 & (area[rows][:, None] < area[cols][None, :]))
    return inside & (resting | contained) & (rows[:, None] != cols[None, :])


def next_to_matrix(positions: np.ndarray, orientations: np.ndarray, extents: np.ndarray,
                   rows: np.ndarray, cols: np.ndarray, *, distance: float,
                   tolerance: float) -> np.ndarray:
    """(len(rows), len(cols)) boolean: is object ``rows[k]`` next to ``cols[l]``?"""
    rows, cols = np.asarray(rows, dtype=int), np.asarray(cols, dtype=int)
    half = world_half_extents(orientations, extents)
    bottom = positions[:, 2] - half[:, 2]
    top = positions[:, 2] + half[:, 2]
    delta = np.abs(positions[rows][:, None, :2] - positions[cols][None, :, :2])
    gaps = np.maximum(0.0, delta - (half[rows][:, None, :2] + half[cols][None, :, :2]))
    near = np.hypot(gaps[..., 0], gaps[..., 1]) <= distance
    overlap = (bottom[rows][:, None] < top[cols][None, :]) & (bottom[cols][None, :] < top[rows][:, None])
    stacked = (on_matrix(positions, orientations, extents, rows, cols, tolerance=tolerance)
               | on_matrix(positions, orientations, extents, cols, rows, tolerance=tolerance).T)
    return near & overlap & ~stacked & (rows[:, None] != cols[None, :])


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
