"""kfsem_csp.geometry: spatial relations (on, next to, footprints) and pose algebra."""

import itertools

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from kfsem_csp import LearningConfig
from kfsem_csp.config import Geometry
from kfsem_csp.geometry import (
    boxes_of,
    centre_over,
    compose_pose,
    compose_pose_floats,
    footprint_contains,
    mean_pose,
    next_to_matrix,
    on_matrix,
    relation_matrix,
    relative_pose,
    world_half_extents,
)
from kfsem_csp.precision import slack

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


@pytest.mark.parametrize("seed", range(5))
def test_composing_one_pose_in_floats_agrees_with_scipy(seed):
    rng = np.random.default_rng(seed)
    frame_p, rel_p = rng.normal(size=(2, 20, 3))
    frame_q, rel_q = Rotation.random(40, random_state=seed).as_quat().reshape(2, 20, 4)
    frame_q[::3] *= 1.0 + 1e-7  # within the records' tolerance: normalised like scipy does
    expected_p, expected_q = compose_pose(frame_p, frame_q, rel_p, rel_q)
    for k in range(20):
        position, orientation = compose_pose_floats(frame_p[k].tolist(), frame_q[k].tolist(),
                                                    rel_p[k].tolist(), rel_q[k].tolist())
        assert position == pytest.approx(expected_p[k], abs=1e-12)
        assert orientation == pytest.approx(expected_q[k], abs=1e-12)  # scipy keeps the sign too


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


def footprint_polygon(position, rotation, extent):
    """The box's shadow on the table, as the convex hull of its eight corners (x, y)."""
    signs = np.array(list(itertools.product((-0.5, 0.5), repeat=3)))
    corners = position + rotation.apply(signs * extent)
    return ConvexHull(corners[:, :2])


def in_polygon(hull, point, eps=1e-9):
    return bool(np.all(hull.equations[:, :2] @ point[:2] + hull.equations[:, 2] <= eps))


def brute_force(positions, orientations, extents, tolerance, distance):
    """The documented definitions, object pair by object pair (footprints as polygons)."""
    n = len(positions)
    rotations = Rotation.from_quat(orientations)
    half = np.abs(rotations.as_matrix()) @ (extents[..., None] / 2)
    half = half[..., 0]
    bottom, top = positions[:, 2] - half[:, 2], positions[:, 2] + half[:, 2]
    hulls = [footprint_polygon(positions[b], rotations[b], extents[b]) for b in range(n)]
    on = np.zeros((n, n), dtype=bool)
    for a in range(n):
        for b in range(n):
            inside = in_polygon(hulls[b], positions[a])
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


def on_edge(x, y, z, ex, ey, ez):
    """A box turned 90 degrees about world x: its y extent stands vertical, z lies along y."""
    return (x, y, z), Rotation.from_euler("x", 90, degrees=True).as_quat(), (ex, ey, ez)


def arrays(*objects):
    positions, orientations, extents = zip(*objects)
    return np.array(positions, float), np.array(orientations, float), np.array(extents, float)


def upright(x, y, z, ex, ey, ez):
    return (x, y, z), UP, (ex, ey, ez)


def test_a_box_on_its_edge_does_not_hold_a_cube_far_beside_it():
    # B is 0.3 wide, 0.2 tall and 0.02 thick; A stands on the table half a metre away along
    # B's thin (horizontal) axis, C is a big far-away plate that only widens the search.
    p, q, e = arrays(on_edge(0, 0, 0.1, 0.3, 0.2, 0.02), upright(0.05, 0.5, 0.02, 0.04, 0.04, 0.04),
                     upright(5, 5, 0.01, 1.0, 1.0, 0.02))
    alone = on_matrix(p, q, e, [1], [0], tolerance=0.01)
    with_far_plate = on_matrix(p, q, e, [1], [0, 2], tolerance=0.01)
    assert not alone[0, 0] and not with_far_plate[0, 0]


def test_a_cube_on_a_box_on_its_edge_is_on_it_within_its_thickness():
    base = on_edge(0, 0, 0.1, 0.3, 0.2, 0.02)  # top at 0.2, footprint |x| <= 0.15, |y| <= 0.01

    def on(y):
        p, q, e = arrays(base, upright(0.05, y, 0.22, 0.04, 0.04, 0.04))
        return bool(on_matrix(p, q, e, [1], [0], tolerance=0.01)[0, 0])

    assert on(0.0) and on(0.01) and on(-0.01)
    assert not on(0.01 + 3 * slack(0.01)) and not on(-0.01 - 3 * slack(0.01))


def test_footprint_of_a_tilted_box_is_its_shadow():
    # A 0.2 x 0.2 x 0.02 slab tilted 45 degrees about x casts a shadow of half-width
    # (0.1 + 0.01) * cos 45 along y.
    rotation = Rotation.from_euler("x", 45, degrees=True)
    shadow = (0.1 + 0.01) * np.cos(np.pi / 4)
    points = np.array([[0.0, shadow - 1e-6, 0.0], [0.0, shadow + 1e-6, 0.0],
                       [0.1, -shadow + 1e-6, 0.0], [0.1 + 1e-6, 0.0, 0.0]])
    inside = footprint_contains(points, np.zeros((4, 3)), np.tile(rotation.as_quat(), (4, 1)),
                                np.tile([0.2, 0.2, 0.02], (4, 1)))
    assert inside.tolist() == [True, False, True, False]


def test_a_centre_over_grown_footprints_is_the_footprint_test_on_grown_boxes():
    rng = np.random.default_rng(7)
    n, margin = 60, 0.015
    positions = rng.uniform(-0.1, 0.1, (n, 3))
    orientations = Rotation.random(n, random_state=11).as_quat()
    extents = rng.uniform(0.02, 0.2, (n, 3))
    boxes = boxes_of(positions, orientations, extents)
    others = np.arange(1, n)
    for grow in (0.0, margin):
        expected = footprint_contains(np.repeat(positions[[0]], n - 1, axis=0), positions[1:],
                                      orientations[1:], extents[1:] + 2 * grow)
        assert centre_over(boxes, 0, others, grow).tolist() == expected.tolist()
    assert 0 < centre_over(boxes, 0, others).sum() < centre_over(boxes, 0, others, margin).sum()


@pytest.mark.parametrize("yaw", [0.0, 30.0, 90.0])
def test_footprint_edges_are_inclusive_with_the_one_slack(yaw):
    rotation = Rotation.from_euler("z", yaw, degrees=True)
    half = np.array([0.15, 0.025, 0.0025])
    edge = np.array([0.15, 0.0, 0.0])  # on the +x edge, in the box's own axes
    outside = np.array([0.15 + 3 * slack(0.15), 0.0, 0.0])
    points = rotation.apply([edge, outside, -edge, [0.0, 0.025, 0.0]])
    if yaw:  # a rotated point is on the edge only to the last bit: no "exactly" to test
        points[:, :2] = np.round(points[:, :2], 15)
    inside = footprint_contains(points, np.zeros((4, 3)), np.tile(rotation.as_quat(), (4, 1)),
                                np.tile(2 * half, (4, 1)))
    assert inside.tolist() == [True, False, True, True]


def test_resting_and_next_to_bounds_are_inclusive():
    tolerance, distance = 0.01, 0.05
    for gap, holds in [(tolerance, True), (tolerance + 3 * slack(tolerance), False)]:
        p, q, e = arrays(upright(0, 0, 0.02, 0.04, 0.04, 0.04),
                         upright(0, 0, 0.04 + gap + 0.02, 0.04, 0.04, 0.04))
        assert on_matrix(p, q, e, [1], [0], tolerance=tolerance)[0, 0] == holds
    for gap, holds in [(distance, True), (distance + 3 * slack(distance), False)]:
        p, q, e = arrays(upright(0, 0, 0.02, 0.04, 0.04, 0.04),
                         upright(0.04 + gap, 0, 0.02, 0.04, 0.04, 0.04))
        assert next_to_matrix(p, q, e, [0], [1], distance=distance,
                              tolerance=tolerance)[0, 0] == holds


def random_tilted_scene(rng, n):
    """Boxes of any orientation (some stood exactly on an edge), some resting on others."""
    extents = rng.uniform(0.01, 0.3, (n, 3))
    rotations = Rotation.random(n, random_state=int(rng.integers(2**31)))
    edge = rng.random(n) < 0.3
    quarter = Rotation.from_euler("zx", np.column_stack([rng.uniform(-180, 180, n),
                                                         np.full(n, 90.0)]), degrees=True)
    quats = np.where(edge[:, None], quarter.as_quat(), rotations.as_quat())
    half = world_half_extents(quats, extents)
    positions = np.column_stack([rng.uniform(0, 0.6, (n, 2)), half[:, 2]])
    for a in np.flatnonzero(rng.random(n) < 0.4):
        b = int(rng.integers(n))
        if a == b:
            continue
        positions[a, :2] = positions[b, :2] + rng.uniform(-0.05, 0.05, 2)
        positions[a, 2] = positions[b, 2] + half[b, 2] + half[a, 2] + rng.uniform(-0.005, 0.005)
    return positions, quats, extents


@pytest.mark.parametrize("seed", range(6))
def test_relations_do_not_depend_on_the_other_objects(seed):
    rng = np.random.default_rng(100 + seed)
    n = 24
    p, q, e = random_tilted_scene(rng, n)
    every = np.arange(n)
    on = on_matrix(p, q, e, every, every, tolerance=0.01)
    near = next_to_matrix(p, q, e, every, every, distance=0.05, tolerance=0.01)
    expected_on, expected_near = brute_force(p, q, e, 0.01, 0.05)
    assert on.any() and near.any()
    assert np.array_equal(on, expected_on) and np.array_equal(near, expected_near)
    for a, b in itertools.product(range(n), repeat=2):  # each pair on its own
        assert on_matrix(p, q, e, [a], [b], tolerance=0.01)[0, 0] == on[a, b]
        assert next_to_matrix(p, q, e, [a], [b], distance=0.05,
                              tolerance=0.01)[0, 0] == near[a, b]
    # Far-away giants in the rows and columns widen every search radius; nothing changes.
    far = rng.uniform(20, 40, (4, 2))
    giants = np.column_stack([far, np.full(4, 1.0)])
    p2 = np.vstack([p, giants])
    q2 = np.vstack([q, Rotation.random(4, random_state=seed).as_quat()])
    e2 = np.vstack([e, np.full((4, 3), 2.0)])
    more = np.arange(n + 4)
    assert np.array_equal(on_matrix(p2, q2, e2, more, more, tolerance=0.01)[:n, :n], on)
    assert np.array_equal(next_to_matrix(p2, q2, e2, more, more, distance=0.05,
                                         tolerance=0.01)[:n, :n], near)


def _pair(a_xyz, b_xyz=(0.0, 0.0, 0.05), a_extent=0.04, b_extent=0.1):
    positions = np.array([a_xyz, b_xyz], dtype=float)
    orientations = np.array([[0, 0, 0, 1.0]] * 2)
    extents = np.array([[a_extent] * 3, [b_extent] * 3], dtype=float)
    return positions, orientations, extents


@pytest.mark.parametrize("noise", [0.0, 0.004])
def test_the_noise_margin_moves_the_on_bounds_by_three_sigma(noise):
    config = LearningConfig(geometry=Geometry(sensor_noise=noise))
    margin = 3 * noise
    gap = config.geometry.on_top_tolerance + margin  # the bottom this far above the support's top
    edge = 0.05 + margin  # the centre this far from the support's centre (its half width 0.05)
    one, two = np.array([0]), np.array([1])
    for xyz, held in [((0.0, 0.0, 0.12 + gap), True),
                      ((0.0, 0.0, 0.12 + gap + 3 * slack(gap + 0.12)), False),
                      ((edge, 0.0, 0.12), True), ((edge + 1e-6, 0.0, 0.12), False)]:
        on = relation_matrix("on", *_pair(xyz), one, two, config)[0, 0]
        assert on == held, (noise, xyz)


def test_next_to_allows_the_noise_margin_beyond_the_distance():
    """The gap may exceed next_to_distance by the sensor-noise margin, and no more."""
    tolerance, distance, margin = 0.01, 0.05, 0.015
    reach = distance + margin
    for gap, given, holds in [(reach, margin, True), (distance + margin / 2, margin, True),
                              (distance + margin / 2, 0.0, False),
                              (reach + 3 * slack(reach), margin, False)]:
        p, q, e = arrays(upright(0, 0, 0.02, 0.04, 0.04, 0.04),
                         upright(0.04 + gap, 0, 0.02, 0.04, 0.04, 0.04))
        assert next_to_matrix(p, q, e, [0], [1], distance=distance, tolerance=tolerance,
                              margin=given)[0, 0] == holds, (gap, given)


def test_noise_cannot_turn_a_neighbour_into_a_container():
    """A banana recorded 14 mm into the apple beside it (within 3 x sensor_noise of its edge),
    on the same plate: it is next to the apple, not in it. An object resting on another keeps
    the noise allowance at the edge."""
    from kfsem_csp import LearningConfig
    from kfsem_csp.geometry import relation_matrix

    config = LearningConfig()
    margin = 3 * config.geometry.sensor_noise
    apple, banana = 0.08, np.array([0.06, 0.03, 0.04])  # the banana's footprint is smaller
    # Both stand on the table; the banana's centre 1 mm inside the apple's grown footprint.
    positions = np.array([[0.0, 0.0, apple / 2], [apple / 2 + margin - 0.001, 0.0, 0.02]])
    orientations = np.array([[0.0, 0.0, 0.0, 1.0]] * 2)
    extents = np.array([[apple, apple, apple], banana])
    rows, cols = np.array([1]), np.array([0])
    assert not relation_matrix("on", positions, orientations, extents, rows, cols, config)[0, 0]
    assert relation_matrix("next_to", positions, orientations, extents, rows, cols, config)[0, 0]
    # A cube resting on a box, its centre as far past the box's edge: still on it.
    on_top = np.array([[0.0, 0.0, 0.02], [0.05 + (margin - 0.001), 0.0, 0.06]])
    cubes = np.array([[0.1, 0.1, 0.04], [0.04, 0.04, 0.04]])
    assert relation_matrix("on", on_top, orientations, cubes, rows, cols, config)[0, 0]
