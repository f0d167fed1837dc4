"""Stage 2: spatial relations and pose algebra."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kfsem_csp.geometry import (
    compose_pose,
    mean_pose,
    next_to_matrix,
    on_matrix,
    relative_pose,
    world_half_extents,
)

UP = [0.0, 0.0, 0.0, 1.0]


def boxes(*specs):
    """specs: (x, y, z, ex, ey, ez[, yaw_deg])"""
    positions = np.array([s[:3] for s in specs], dtype=float)
    extents = np.array([s[3:6] for s in specs], dtype=float)
    yaws = [s[6] if len(s) > 6 else 0.0 for s in specs]
    orientations = Rotation.from_euler("z", np.array(yaws)[:, None], degrees=True).as_quat()
    return positions, orientations, extents


def relations(specs):
    p, q, e = boxes(*specs)
    idx = np.arange(len(specs))
    on = on_matrix(p, q, e, idx, idx, tolerance=0.01)
    near = next_to_matrix(p, q, e, idx, idx, distance=0.05, tolerance=0.01)
    return on, near


def test_cube_resting_on_cylinder_is_on_and_not_next_to():
    on, near = relations([(0, 0, 0.015, 0.03, 0.03, 0.03), (0, 0.002, 0.05, 0.04, 0.04, 0.04)])
    assert on.tolist() == [[False, False], [True, False]]
    assert not near.any()


def test_fruit_in_a_box_is_in_it_even_below_the_rim():
    on, _ = relations([(0, 0, 0.04, 0.21, 0.15, 0.08), (0.05, 0, 0.04, 0.06, 0.06, 0.06)])
    assert on[1, 0] and not on[0, 1]


def test_next_to_needs_a_small_gap_and_overlapping_heights():
    on, near = relations([(0, 0, 0.02, 0.04, 0.04, 0.04), (0.06, 0, 0.02, 0.04, 0.04, 0.04),
                          (0.3, 0, 0.02, 0.04, 0.04, 0.04), (0.06, 0, 0.5, 0.04, 0.04, 0.04)])
    assert near[0, 1] and near[1, 0]
    assert not near[0, 2] and not near[0, 3]
    assert not on.any()


def test_footprint_follows_the_objects_yaw():
    # A long thin area turned 90 degrees: a point off its short axis is outside.
    specs_straight = [(0, 0, 0.0025, 0.3, 0.05, 0.005), (0.1, 0, 0.0275, 0.04, 0.04, 0.04)]
    specs_turned = [(0, 0, 0.0025, 0.3, 0.05, 0.005, 90.0), (0.1, 0, 0.0275, 0.04, 0.04, 0.04)]
    assert relations(specs_straight)[0][1, 0]
    assert not relations(specs_turned)[0][1, 0]


def test_world_half_extents_of_a_yawed_box():
    _, q, e = boxes((0, 0, 0, 0.2, 0.0001, 0.1, 90.0))
    assert world_half_extents(q, e)[0] == pytest.approx([0.00005, 0.1, 0.05], abs=1e-9)


def test_relative_then_compose_is_identity():
    rng = np.random.default_rng(3)
    frame_p, pose_p = rng.normal(size=3), rng.normal(size=3)
    frame_q, pose_q = Rotation.random(2, random_state=4).as_quat()
    rel_p, rel_q = relative_pose(frame_p, frame_q, pose_p, pose_q)
    back_p, back_q = compose_pose(frame_p, frame_q, rel_p, rel_q)
    assert back_p == pytest.approx(pose_p)
    assert Rotation.from_quat(back_q).approx_equal(Rotation.from_quat(pose_q))


def test_mean_pose_uses_markley_mean_and_reports_spread():
    rotations = Rotation.from_euler("z", [[-10], [0], [10]], degrees=True)
    quats = rotations.as_quat()
    quats[1] *= -1  # the same rotation with the other sign must not matter
    pose = mean_pose(np.array([[0, 0, 0], [0, 0, 0.01], [0, 0, 0.02]]), quats)
    assert Rotation.from_quat(pose["orientation"]).magnitude() == pytest.approx(0, abs=1e-9)
    assert pose["orientation"][3] > 0
    assert pose["position"] == pytest.approx([0, 0, 0.01])
    assert pose["angular_std_deg"] == pytest.approx(np.sqrt(200 / 3))
    assert pose["position_std"][2] == pytest.approx(np.std([0, 0.01, 0.02]))


def brute_force(positions, orientations, extents, tolerance, distance):
    """The documented definitions, object pair by object pair."""
    n = len(positions)
    rotations = Rotation.from_quat(orientations)
    half = np.abs(rotations.as_matrix()) @ (extents[..., None] / 2)
    half = half[..., 0]
    bottom, top = positions[:, 2] - half[:, 2], positions[:, 2] + half[:, 2]
    on = np.zeros((n, n), dtype=bool)
    for a in range(n):
        for b in range(n):
            local = rotations[b].inv().apply(positions[a] - positions[b])
            inside = abs(local[0]) <= extents[b, 0] / 2 and abs(local[1]) <= extents[b, 1] / 2
            resting = abs(bottom[a] - top[b]) <= tolerance
            contained = (bottom[b] - tolerance <= bottom[a] < top[b]
                         and extents[a, 0] * extents[a, 1] < extents[b, 0] * extents[b, 1])
            on[a, b] = a != b and inside and (resting or contained)
    near = np.zeros((n, n), dtype=bool)
    for a in range(n):
        for b in range(n):
            gx = max(0.0, abs(positions[a, 0] - positions[b, 0]) - half[a, 0] - half[b, 0])
            gy = max(0.0, abs(positions[a, 1] - positions[b, 1]) - half[a, 1] - half[b, 1])
            near[a, b] = (a != b and np.hypot(gx, gy) <= distance and bottom[a] < top[b]
                          and bottom[b] < top[a] and not on[a, b] and not on[b, a])
    return on, near


@pytest.mark.parametrize("seed", range(8))
def test_relations_equal_the_definitions_on_random_boxes(seed):
    rng = np.random.default_rng(seed)
    n = 40
    extents = rng.uniform(0.02, 0.25, (n, 3))
    positions = np.column_stack([rng.uniform(0, 0.8, (n, 2)), extents[:, 2] / 2])
    stacked = rng.random(n) < 0.3  # some objects stand on a random other one
    for a in np.flatnonzero(stacked):
        b = rng.integers(n)
        positions[a, :2] = positions[b, :2] + rng.uniform(-0.03, 0.03, 2)
        positions[a, 2] = positions[b, 2] + extents[b, 2] / 2 + extents[a, 2] / 2
    yaw = rng.uniform(-180, 180, (n, 1))
    tilt = np.where(rng.random((n, 1)) < 0.2, rng.uniform(-20, 20, (n, 1)), 0.0)
    orientations = Rotation.from_euler("zx", np.hstack([yaw, tilt]), degrees=True).as_quat()
    everything = np.arange(n)
    on = on_matrix(positions, orientations, extents, everything, everything, tolerance=0.01)
    near = next_to_matrix(positions, orientations, extents, everything, everything,
                          distance=0.05, tolerance=0.01)
    expected_on, expected_near = brute_force(positions, orientations, extents, 0.01, 0.05)
    assert on.any() and near.any()
    assert np.array_equal(on, expected_on)
    assert np.array_equal(near, expected_near)
    rows, cols = everything[::3], everything[1::2]  # sub-blocks agree too
    assert np.array_equal(on_matrix(positions, orientations, extents, rows, cols, tolerance=0.01),
                          expected_on[np.ix_(rows, cols)])
