"""Poses and the spatial relations "on top of / in" and "next to".

Objects are oriented boxes: a centre, a rotation and a full extent along the
object's own axes. Relations are computed for whole arrays of objects at once
(rows against columns), so learning and reproduction share one definition,
and a pair's relation never depends on which other objects are in the arrays.

Definitions (thresholds from :class:`~kfsem_csp.LearningConfig`; every
threshold is an inclusive bound with the one slack of
:mod:`kfsem_csp.precision`):

* **B's footprint** is B's oriented box projected onto the world x-y plane:
  the points (x, y) for which some height t puts (x, y, t) inside the box.
  For an upright (possibly yawed) box this is its x-y rectangle; for a
  tilted one (a box stood on its edge) it is the shadow it casts straight
  down.
* **A on B** (on top of, or in): A's centre (x, y) lies inside B's
  footprint, and either A's bottom is within ``on_top_tolerance`` of B's
  top, or A's bottom lies between B's bottom (less the tolerance) and B's
  top while A's base (extent x times extent y, in its own axes) is smaller
  than B's (A is inside B, like a fruit in a box).
* **A next to B**: neither is on the other, their vertical ranges overlap,
  and the horizontal gap between their world-aligned bounding rectangles is
  at most ``next_to_distance``.

With ``sensor_noise``, each of these thresholds allows ``NOISE_MARGIN`` standard
deviations more, except one: an object *in* another keeps its centre inside the
footprint, so that a neighbour recorded a few mm into the fruit beside it is not in it.

Heights and world-aligned rectangles come from the rotated boxes' axis-aligned
bounds, so a tilted or yawed object is handled without special cases.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import chain
from typing import Literal, NamedTuple

import numpy as np

from .errors import ModelFileError
from .precision import at_most, slack
from .quaternions import apply, as_matrix, multiply

__all__ = [
    "RELATIONS",
    "SpatialRelationName",
    "world_half_extents",
    "footprint_gaps",
    "within_reach",
    "footprint_contains",
    "centre_over",
    "on_pairs",
    "on_matrix",
    "next_to_pairs",
    "next_to_matrix",
    "Boxes",
    "boxes_of",
    "relation_pairs_in",
    "relation_matrix",
    "relation_matrix_in",
    "relative_pose",
    "compose_pose",
    "compose_pose_floats",
    "mean_pose",
]


#: Relations allow this many standard deviations of position noise (``sensor_noise``).
NOISE_MARGIN = 3.0
SpatialRelationName = Literal["on", "next_to", "has"]
#: The spatial relations, in the order learning looks for them and names situational groups.
RELATIONS: tuple[SpatialRelationName, ...] = ("on", "next_to", "has")


def world_half_extents(orientations: np.ndarray, extents: np.ndarray) -> np.ndarray:
    """Half-extents (n, 3) of the world-axis-aligned boxes around oriented boxes."""
    return _aligned_half(as_matrix(orientations), extents)


def _aligned_half(matrices: np.ndarray, extents: np.ndarray) -> np.ndarray:
    """World-axis-aligned half-extents from rotation matrices (n, 3, 3)."""
    return np.einsum("nij,nj->ni", np.abs(matrices), extents / 2.0)


class Boxes(NamedTuple):
    """Every object's box of one keyframe or scene, with what the relations need: built
    once (:func:`boxes_of`) and handed to each relation asked of it."""

    positions: np.ndarray
    axes: np.ndarray  # (n, 3, 3), row i: local axis u_i in world coordinates
    extents: np.ndarray
    half: np.ndarray  # world-axis-aligned half-extents
    bottom: np.ndarray
    top: np.ndarray
    reach: np.ndarray  # half-diagonal of each world rectangle


def boxes_of(positions: np.ndarray, orientations: np.ndarray, extents: np.ndarray) -> Boxes:
    """The :class:`Boxes` of objects' centres, orientations (x, y, z, w) and full extents."""
    matrices = as_matrix(orientations)
    half = _aligned_half(matrices, extents)
    return Boxes(positions, matrices.transpose(0, 2, 1), extents, half,
                 positions[:, 2] - half[:, 2], positions[:, 2] + half[:, 2],
                 np.hypot(half[:, 0], half[:, 1]))


def _search_radius(reach: np.ndarray, widest: float, margin: float) -> np.ndarray:
    """A radius no related pair's centres are farther apart than (a true upper bound).

    A footprint lies inside the world rectangle of half-diagonal ``reach``, so
    two centres whose objects are on each other, or within ``margin`` of each
    other, are at most ``reach_a + reach_b + margin`` apart. The pad covers
    what the exact tests admit beyond that: the slack of the margin and of the
    footprint edges (a few 1e-9 per metre) and the tree's own rounding.
    """
    radius = reach + widest + margin + slack(margin)
    return radius + 1e-6 * (1.0 + radius)


#: Pairs below which the centres' distances are compared directly: building and querying a
#: k-d tree costs more (one released object against a scene's others).
_ALL_PAIRS_UP_TO = 4096


def _near_pairs(boxes: Boxes, rows: np.ndarray, cols: np.ndarray,
                margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (into rows, cols) whose footprints may be within ``margin``.

    A k-d tree on the centres keeps relation masks of large scenes near
    linear in the number of objects: only boxes whose bounding circles come
    within the margin are examined exactly. Every pair that can be related is
    among those returned, whatever else ``rows`` and ``cols`` hold.
    """
    if rows.size == 0 or cols.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    positions, reach = boxes.positions, boxes.reach
    radius = _search_radius(reach[rows], float(reach[cols].max()), margin)
    if rows.size * cols.size <= _ALL_PAIRS_UP_TO:  # fewer pairs than a tree costs: test all
        apart = np.hypot(*(positions[rows, None, :2] - positions[None, cols, :2]).transpose(2, 0, 1))
        i, j = np.nonzero(apart <= radius[:, None])
        return i.astype(np.int64), j.astype(np.int64)
    from scipy.spatial import cKDTree  # scipy.spatial costs ~0.5 s to import: large scenes only

    tree = cKDTree(positions[cols, :2])
    found = tree.query_ball_point(positions[rows, :2], r=radius)
    lengths = np.fromiter(map(len, found), dtype=np.int64, count=len(found))
    i = np.repeat(np.arange(rows.size), lengths)
    j = np.fromiter(chain.from_iterable(found), dtype=np.int64, count=i.size)
    return i, j


def footprint_gaps(positions: np.ndarray, half: np.ndarray, a: np.ndarray,
                   b: np.ndarray) -> np.ndarray:
    """For object pairs (a[k], b[k]): the horizontal gap between their world rectangles."""
    gaps = np.maximum(0.0, np.abs(positions[a, :2] - positions[b, :2]) - (half[a, :2] + half[b, :2]))
    return np.hypot(gaps[:, 0], gaps[:, 1])


def within_reach(boxes: Boxes, obj: int, others: np.ndarray,
                 reach: float) -> list[tuple[int, float]]:
    """Of ``others``, the objects whose world rectangles come within ``reach`` of object
    ``obj``'s, with those gaps: nearest first, then by index."""
    gaps = footprint_gaps(boxes.positions, boxes.half, np.full(len(others), obj), others)
    near = [(int(k), float(gap)) for k, gap in zip(others, gaps) if gap <= reach]
    return sorted(near, key=lambda item: (item[1], item[0]))


def footprint_contains(points: np.ndarray, centres: np.ndarray, orientations: np.ndarray,
                       extents: np.ndarray) -> np.ndarray:
    """For k pairs: is ``points[k]`` (x, y; z ignored) inside box k's footprint?

    The footprint is the box projected onto the world x-y plane: the point is
    inside when some height t puts (x, y, t) in the box, i.e. for every local
    axis u_i (half extent e_i) ``|u_i . d + t * u_i,z| <= e_i`` with d the
    horizontal offset from the centre. Each axis bounds t to an interval (all
    t, or none, for an axis with no vertical component); the point is inside
    when the three intervals meet. The edges are inclusive with the slack of
    :mod:`kfsem_csp.precision`.
    """
    axes = as_matrix(orientations).transpose(0, 2, 1)
    return _in_shadow(np.asarray(points, dtype=float), np.asarray(centres, dtype=float), axes,
                      np.asarray(extents, dtype=float))


def centre_over(boxes: Boxes, obj: int, others: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """For each of ``others``: does object ``obj``'s centre lie inside its footprint, each
    footprint grown by ``margin`` along its box's own axes (:func:`footprint_contains`)?"""
    points = np.repeat(boxes.positions[[obj]], others.size, axis=0)
    return _in_shadow(points, boxes.positions[others], boxes.axes[others],
                      boxes.extents[others], margin)


def _in_shadow(points: np.ndarray, centres: np.ndarray, axes: np.ndarray,
               extents: np.ndarray, margin: float | np.ndarray = 0.0) -> np.ndarray:
    """:func:`footprint_contains` with the boxes' local axes (rows of ``axes``) given,
    each box grown by ``margin`` along its own axes (room for measurement noise; one per box
    as a column, or one for all)."""
    offset = points[:, :3] - centres
    offset[:, 2] = 0.0
    along = np.einsum("kij,kj->ki", axes, offset)  # u_i . d
    rise = axes[:, :, 2]  # u_i,z: how far the axis climbs per unit of t
    # An axis pointing down bounds t like the same axis pointing up: flip it.
    along = np.where(rise < 0.0, -along, along)
    rise = np.abs(rise)
    half = extents / 2.0 + margin
    reach = half + slack(half)
    level = rise == 0.0
    safe = np.where(level, 1.0, rise)
    # A level axis admits every t when the point is within its extent, else none.
    flat_ok = at_most(np.abs(along), half)
    with np.errstate(over="ignore"):  # a nearly level axis bounds t very loosely: inf is right
        lowest = np.where(level, np.where(flat_ok, -np.inf, np.inf), (-reach - along) / safe)
        highest = np.where(level, np.where(flat_ok, np.inf, -np.inf), (reach - along) / safe)
    return lowest.max(axis=1) <= highest.min(axis=1)


def _on_pairs(boxes: Boxes, a: np.ndarray, b: np.ndarray, tolerance: float,
              margin: float = 0.0) -> np.ndarray:
    """For object pairs (a[k], b[k]): is a on or in b? ``margin``: see :func:`on_matrix`."""
    positions, extents, bottom, top = boxes.positions, boxes.extents, boxes.bottom, boxes.top
    tolerance += margin
    resting = at_most(np.abs(bottom[a] - top[b]), tolerance)
    area = extents[:, 0] * extents[:, 1]
    contained = (at_most(bottom[b] - bottom[a], tolerance) & (bottom[a] < top[b])
                 & (area[a] < area[b]))
    on = (resting | contained) & (a != b)
    # The footprint test is the costly one: only for the pairs the heights allow. Noise may
    # carry the centre of an object resting on another past its edge, so resting gets the
    # margin; "in" does not: a neighbour recorded a few mm into a fruit beside it would
    # otherwise be inside it (and so no longer next to it), while a real container's
    # contents stand well inside its footprint.
    k = np.flatnonzero(on)
    grown = np.where(resting[k], margin, 0.0)
    on[k] = _in_shadow(positions[a[k]], positions[b[k]], boxes.axes[b[k]], extents[b[k]],
                       grown[:, None])
    return on


def on_pairs(positions: np.ndarray, orientations: np.ndarray, extents: np.ndarray,
             rows: np.ndarray, cols: np.ndarray, *, tolerance: float,
             margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (k, l) into rows, cols with object ``rows[k]`` on or in ``cols[l]``.

    ``margin`` allows for measurement noise: the centre of an object resting on
    another may lie that far outside its footprint, and the bottom that much farther
    than ``tolerance`` from the top. An object *in* another keeps its centre inside
    the footprint: a neighbour recorded a few mm into a fruit beside it is not in it.
    An object is never on itself.
    """
    return _on_in(boxes_of(positions, orientations, extents), rows, cols, tolerance, margin)


def _on_in(boxes: Boxes, rows: np.ndarray, cols: np.ndarray, tolerance: float,
           margin: float) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    i, j = _near_pairs(boxes, rows, cols, 2.0 * margin)
    if i.size:
        on = _on_pairs(boxes, rows[i], cols[j], tolerance, margin)
        i, j = i[on], j[on]
    return i, j


def on_matrix(positions: np.ndarray, orientations: np.ndarray, extents: np.ndarray,
              rows: np.ndarray, cols: np.ndarray, *, tolerance: float,
              margin: float = 0.0) -> np.ndarray:
    """(len(rows), len(cols)) boolean: is object ``rows[k]`` on or in ``cols[l]``?
    (:func:`on_pairs` as a mask.)"""
    mask = np.zeros((len(rows), len(cols)), dtype=bool)
    mask[on_pairs(positions, orientations, extents, rows, cols, tolerance=tolerance,
                  margin=margin)] = True
    return mask


def next_to_pairs(positions: np.ndarray, orientations: np.ndarray, extents: np.ndarray,
                  rows: np.ndarray, cols: np.ndarray, *, distance: float,
                  tolerance: float, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (k, l) into rows, cols with object ``rows[k]`` next to ``cols[l]``.

    ``margin`` allows for measurement noise: the gap may exceed ``distance`` and
    the heights miss overlapping by that much (and "on", which excludes "next
    to", allows it too).
    """
    return _next_to_in(boxes_of(positions, orientations, extents), rows, cols, distance,
                       tolerance, margin)


def _next_to_in(boxes: Boxes, rows: np.ndarray, cols: np.ndarray, distance: float,
                tolerance: float, margin: float) -> tuple[np.ndarray, np.ndarray]:
    distance += margin
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    half, bottom, top = boxes.half, boxes.bottom, boxes.top
    i, j = _near_pairs(boxes, rows, cols, distance)
    a, b = rows[i], cols[j]
    close = (at_most(footprint_gaps(boxes.positions, half, a, b), distance)
             & (bottom[a] < top[b] + margin) & (bottom[b] < top[a] + margin) & (a != b))
    i, j, a, b = i[close], j[close], a[close], b[close]  # only these can be next to
    if i.size:
        stacked = (_on_pairs(boxes, a, b, tolerance, margin)
                   | _on_pairs(boxes, b, a, tolerance, margin))
        i, j = i[~stacked], j[~stacked]
    return i, j


def next_to_matrix(positions: np.ndarray, orientations: np.ndarray, extents: np.ndarray,
                   rows: np.ndarray, cols: np.ndarray, *, distance: float,
                   tolerance: float, margin: float = 0.0) -> np.ndarray:
    """(len(rows), len(cols)) boolean: is object ``rows[k]`` next to ``cols[l]``?
    (:func:`next_to_pairs` as a mask.)"""
    mask = np.zeros((len(rows), len(cols)), dtype=bool)
    mask[next_to_pairs(positions, orientations, extents, rows, cols, distance=distance,
                       tolerance=tolerance, margin=margin)] = True
    return mask


def relation_pairs_in(relation: str, boxes: Boxes, rows: np.ndarray, cols: np.ndarray,
                      config) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (k, l) into rows, cols in a task model's relation, rows its source.

    ``"on"``: ``rows[k]`` is on or in ``cols[l]``; ``"next_to"``: they are next
    to each other; ``"has"``: ``cols[l]`` is on or in ``rows[k]``. Thresholds
    come from ``config.geometry`` (a :class:`~kfsem_csp.LearningConfig`'s
    :class:`~kfsem_csp.config.Geometry`), with a margin of three times its
    ``sensor_noise`` for measurement noise. ``boxes``
    (:func:`boxes_of`) are built once for a keyframe or scene asked several
    relations.
    """
    geometry = config.geometry
    margin = NOISE_MARGIN * geometry.sensor_noise
    if relation == "on":
        return _on_in(boxes, rows, cols, geometry.on_top_tolerance, margin)
    if relation == "has":
        j, i = _on_in(boxes, cols, rows, geometry.on_top_tolerance, margin)
        return i, j
    if relation == "next_to":
        return _next_to_in(boxes, rows, cols, geometry.next_to_distance,
                           geometry.on_top_tolerance, margin)
    raise ModelFileError(f"unknown spatial relation {relation!r}; "
                         "expected 'on', 'next_to' or 'has'")


def relation_matrix(relation: str, positions: np.ndarray, orientations: np.ndarray,
                    extents: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                    config) -> np.ndarray:
    """(len(rows), len(cols)) boolean for a task model's relation (:func:`relation_pairs_in`)."""
    return relation_matrix_in(relation, boxes_of(positions, orientations, extents), rows, cols,
                              config)


def relation_matrix_in(relation: str, boxes: Boxes, rows: np.ndarray, cols: np.ndarray,
                       config) -> np.ndarray:
    """:func:`relation_matrix` of boxes built once (:func:`boxes_of`)."""
    mask = np.zeros((len(rows), len(cols)), dtype=bool)
    mask[relation_pairs_in(relation, boxes, rows, cols, config)] = True
    return mask


def relative_pose(frame_position: np.ndarray, frame_orientation: np.ndarray,
                  position: np.ndarray, orientation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A pose expressed in another pose's frame: ``frame^-1 * pose`` (learning only)."""
    from scipy.spatial.transform import Rotation  # not on the reproduction path

    to_frame = Rotation.from_quat(frame_orientation).inv()
    rel_position = to_frame.apply(np.asarray(position) - np.asarray(frame_position))
    rel_orientation = (to_frame * Rotation.from_quat(orientation)).as_quat()
    return rel_position, rel_orientation


def compose_pose(frame_position: np.ndarray, frame_orientation: np.ndarray,
                 rel_position: np.ndarray, rel_orientation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`relative_pose`: ``frame * relative``."""
    position = np.asarray(frame_position) + apply(frame_orientation, rel_position)
    return position, multiply(frame_orientation, rel_orientation)


def compose_pose_floats(frame_position: Sequence[float], frame_orientation: Sequence[float],
                        rel_position: Sequence[float], rel_orientation: Sequence[float]
                        ) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """:func:`compose_pose` for one pose in plain floats, for the few targets of a solve.

    :func:`compose_pose` on arrays of one pose spends 0.05-0.15 ms on numpy's per-call
    overhead (scipy's ``Rotation`` took as long): most of what a paper-size ``solve()``
    would spend on its targets. This is the same composition (the rotated offset
    ``v + w t + u x t`` with ``t = 2 u x v``, and the Hamilton product), on normalised
    quaternions as scipy normalises them; the tests hold it to :func:`compose_pose`.
    """
    px, py, pz = frame_position
    ux, uy, uz, w = _unit(frame_orientation)
    rx, ry, rz = rel_position
    vx, vy, vz, vw = _unit(rel_orientation)
    tx, ty, tz = 2.0 * (uy * rz - uz * ry), 2.0 * (uz * rx - ux * rz), 2.0 * (ux * ry - uy * rx)
    position = (px + rx + w * tx + uy * tz - uz * ty,
                py + ry + w * ty + uz * tx - ux * tz,
                pz + rz + w * tz + ux * ty - uy * tx)
    orientation = (w * vx + vw * ux + uy * vz - uz * vy,
                   w * vy + vw * uy + uz * vx - ux * vz,
                   w * vz + vw * uz + ux * vy - uy * vx,
                   w * vw - ux * vx - uy * vy - uz * vz)
    return position, orientation


def _unit(quaternion: Sequence[float]) -> tuple[float, float, float, float]:
    x, y, z, w = quaternion
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    return x / norm, y / norm, z / norm, w / norm


def mean_pose(positions: np.ndarray, orientations: np.ndarray) -> dict:
    """Average poses: the mean position and Markley's quaternion mean.

    Returns the mean pose with its spread across the samples: the standard
    deviation of each position axis and the RMS angle (degrees) between each
    sample's orientation and the mean.
    """
    from scipy.spatial.transform import Rotation  # learning only: not on the reproduction path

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
