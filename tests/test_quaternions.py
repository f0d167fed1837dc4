"""kfsem_csp.quaternions gives what scipy's Rotation gives (issue 26: the reproduction path
without scipy), and the poses built on it are the ones the Rotation code built.

The quaternions are random unit ones, the same scaled (lengths 1e-3 to 1e3: each function
normalises as ``Rotation.from_quat`` does), ones near w = 0 of either sign, and negated ones
(the same rotation; a composition keeps the sign scipy gives it). Every value is held to
scipy within 1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kfsem_csp import quaternions
from kfsem_csp.geometry import boxes_of, compose_pose
from kfsem_csp.results import Target

TOLERANCE = 1e-12
N = 3000


def _quaternions(seed: int, n: int = N) -> np.ndarray:
    """``n`` quaternions (x, y, z, w) of the four sorts above, a quarter each, shuffled."""
    rng = np.random.default_rng(seed)
    unit = Rotation.random(n, rng=rng).as_quat()
    scaled = unit * 10.0 ** rng.uniform(-3.0, 3.0, size=(n, 1))
    near_zero_w = unit.copy()
    near_zero_w[:, 3] = rng.choice([-1.0, 1.0], size=n) * 10.0 ** rng.uniform(-16, -6, size=n)
    near_zero_w[::8, 3] = 0.0  # and some exactly 0
    quarter = n // 4
    mixed = np.concatenate([unit[:quarter], scaled[quarter:2 * quarter],
                            near_zero_w[2 * quarter:3 * quarter], -unit[3 * quarter:]])
    return mixed[rng.permutation(n)]


@pytest.fixture(scope="module")
def pairs() -> tuple[np.ndarray, np.ndarray]:
    return _quaternions(1), _quaternions(2)


def test_as_matrix_is_scipys(pairs):
    a, _ = pairs
    np.testing.assert_allclose(quaternions.as_matrix(a), Rotation.from_quat(a).as_matrix(),
                               rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(quaternions.as_matrix(a[7]), Rotation.from_quat(a[7]).as_matrix(),
                               rtol=0, atol=TOLERANCE)


def test_multiply_is_scipys_composition_sign_included(pairs):
    a, b = pairs
    expected = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()
    np.testing.assert_allclose(quaternions.multiply(a, b), expected, rtol=0, atol=TOLERANCE)
    # scipy's result is not canonical: negating a factor negates it, here too
    negated = (Rotation.from_quat(-a) * Rotation.from_quat(b)).as_quat()
    np.testing.assert_allclose(negated, -expected, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(quaternions.multiply(-a, b), negated, rtol=0, atol=TOLERANCE)
    # one quaternion against many, both ways round, and one against one
    np.testing.assert_allclose(quaternions.multiply(a[0], b),
                               (Rotation.from_quat(a[0]) * Rotation.from_quat(b)).as_quat(),
                               rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(quaternions.multiply(a, b[0]),
                               (Rotation.from_quat(a) * Rotation.from_quat(b[0])).as_quat(),
                               rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(quaternions.multiply(a[3], b[5]),
                               (Rotation.from_quat(a[3]) * Rotation.from_quat(b[5])).as_quat(),
                               rtol=0, atol=TOLERANCE)


def test_apply_is_scipys(pairs):
    a, _ = pairs
    v = np.random.default_rng(3).normal(scale=2.0, size=(N, 3))
    rotations = Rotation.from_quat(a)
    for q, vectors, expected in [(a, v, rotations.apply(v)),
                                 (a, v[0], rotations.apply(v[0])),
                                 (a[0], v, rotations[0].apply(v)),
                                 (a[0], v[0], rotations[0].apply(v[0]))]:
        turned = quaternions.apply(q, vectors)
        assert turned.shape == expected.shape
        np.testing.assert_allclose(turned, expected, rtol=0, atol=TOLERANCE)


def test_no_quaternion_gives_empty_arrays_and_a_zero_one_is_refused_as_scipy_refuses_it():
    none = np.zeros((0, 4))
    none.flags.writeable = False  # a Scene's arrays are read-only
    assert quaternions.as_matrix(none).shape == (0, 3, 3)
    assert quaternions.apply(none, np.zeros((0, 3))).shape == (0, 3)
    assert quaternions.multiply(none, [0.0, 0.0, 0.0, 1.0]).shape == (0, 4)
    zero = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="zero norm") as scipys:
        Rotation.from_quat(zero)
    for function in (quaternions.as_matrix, lambda q: quaternions.multiply(q, q[::-1])):
        with pytest.raises(ValueError, match=str(scipys.value)):
            function(zero)


# ---- what the reproduction path builds on it: as the Rotation code built it ----------------

def test_composing_poses_is_what_the_rotation_code_gave(pairs):
    """geometry.compose_pose was ``p + R(f).apply(r)`` and ``(R(f) * R(q)).as_quat()``."""
    a, b = pairs
    rng = np.random.default_rng(4)
    frame_p, rel_p = rng.normal(size=(2, N, 3))
    position, orientation = compose_pose(frame_p, a, rel_p, b)
    np.testing.assert_allclose(position, frame_p + Rotation.from_quat(a).apply(rel_p),
                               rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(orientation, (Rotation.from_quat(a) * Rotation.from_quat(b))
                               .as_quat(), rtol=0, atol=TOLERANCE)
    one_p, one_q = compose_pose(frame_p[0], a[0], rel_p[1], b[1])
    assert one_p.shape == (3,) and one_q.shape == (4,)
    np.testing.assert_allclose(one_q, (Rotation.from_quat(a[0]) * Rotation.from_quat(b[1]))
                               .as_quat(), rtol=0, atol=TOLERANCE)


def test_the_boxes_are_the_ones_scipys_matrices_give(pairs):
    """boxes_of (every spatial relation) took its axes from ``Rotation.as_matrix``."""
    a, _ = pairs
    unit = a / np.linalg.norm(a, axis=1, keepdims=True)  # scenes hold unit quaternions
    rng = np.random.default_rng(5)
    positions, extents = rng.normal(size=(N, 3)), rng.uniform(0.01, 0.3, size=(N, 3))
    matrices = Rotation.from_quat(unit).as_matrix()
    boxes = boxes_of(positions, unit, extents)
    np.testing.assert_allclose(boxes.axes, matrices.transpose(0, 2, 1), rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(boxes.half, np.einsum("nij,nj->ni", np.abs(matrices), extents / 2),
                               rtol=0, atol=TOLERANCE)


def test_a_targets_matrix_is_scipys():
    q = _quaternions(7, 8)[3]
    target = Target("c2", "open", (0.1, -0.2, 0.3), tuple(q.tolist()), None)
    expected = np.eye(4)
    expected[:3, :3] = Rotation.from_quat(q).as_matrix()
    expected[:3, 3] = (0.1, -0.2, 0.3)
    np.testing.assert_allclose(target.matrix, expected, rtol=0, atol=TOLERANCE)
