"""kfsem_csp.records: records built directly are validated, copied, read-only and in the total id order."""

import itertools
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kfsem_csp import Demonstration, DemonstrationSet, InputFormatError, KfsemError, Scene
from kfsem_csp.records import (
    CONTINUOUS_LIMIT,
    COORDINATE_LIMIT,
    DISCRETE_INTEGER_LIMIT,
    QUATERNION_TOLERANCE,
    _order,
    natural_key,
)

IDENTITY = [0.0, 0.0, 0.0, 1.0]


# --------------------------------------------------------------------------- natural_key


def test_natural_key_orders_numbers_by_value():
    ids = ["O10", "O2", "O1", "B", "A10", "A9", "O"]
    assert sorted(ids, key=natural_key) == ["A9", "A10", "B", "O", "O1", "O2", "O10"]


def test_natural_key_never_ties_distinct_ids():
    assert natural_key("O01") != natural_key("O1")
    ids = ["O1", "O01", "A1", "A01", "O001", "A1x", "A01x"]
    orders = {tuple(sorted(p, key=natural_key)) for p in itertools.permutations(ids[:5])}
    assert len(orders) == 1  # shuffling never changes the result
    assert sorted(ids, key=natural_key) == ["A01", "A1", "A01x", "A1x", "O001", "O01", "O1"]


def test_natural_key_reads_only_ascii_digits():
    # '²' and Arabic-Indic digits match \d but are text here (int('²') raises).
    assert sorted(["O²", "O2", "O١"], key=natural_key) == ["O2", "O²", "O١"]


def test_natural_key_has_no_digit_limit():
    long = "O" + "9" * 5000  # int() of it raises ValueError in Python >= 3.11
    assert sorted([long, "O10"], key=natural_key) == ["O10", long]


@settings(max_examples=200, derandomize=True, database=None, deadline=None)
@given(st.lists(st.text(alphabet="aAO0129²_", max_size=6), unique=True, max_size=8),
       st.randoms(use_true_random=False))
def test_natural_key_is_a_total_order(ids, rng):
    keys = [natural_key(i) for i in ids]
    assert len(set(keys)) == len(ids)  # injective: no two ids compare equal
    shuffled = list(ids)
    rng.shuffle(shuffled)
    assert sorted(shuffled, key=natural_key) == sorted(ids, key=natural_key)


@settings(max_examples=300, derandomize=True, database=None, deadline=None)
@given(st.lists(st.text(alphabet=st.sampled_from("aAO0129²_-\x01\x00 "), max_size=7),
                unique=True, max_size=10)
       | st.lists(st.from_regex(r"[A-Z]?[0-9]{1,25}[a-z]?", fullmatch=True), unique=True,
                  max_size=10))
def test_the_fast_sort_keeps_the_natural_order(ids):
    order = _order(tuple(ids))
    result = list(ids) if order is None else [ids[i] for i in order]
    assert result == sorted(ids, key=natural_key)


# --------------------------------------------------------------------------- Scene


def scene_fields(n=3, **changes):
    rng = np.random.default_rng(0)
    fields = {
        "object_ids": tuple(f"O{i + 1}" for i in range(n)),
        "positions": rng.uniform(-1, 1, (n, 3)),
        "orientations": np.tile(IDENTITY, (n, 1)),
        "extents": np.full((n, 3), 0.04),
        "attributes": {"color": tuple(["red", "blue", "green", "red"][i % 4] for i in range(n)),
                       "size": tuple(0.01 * (i + 1) for i in range(n))},
    }
    fields.update(changes)
    return fields


def test_scene_sorts_ids_and_permutes_every_column():
    fields = scene_fields(4, object_ids=("O10", "O2", "O01", "O1"))
    scene = Scene(**fields)
    assert scene.object_ids == ("O01", "O1", "O2", "O10")
    order = [2, 3, 1, 0]
    assert np.array_equal(scene.positions, fields["positions"][order])
    assert np.array_equal(scene.extents, fields["extents"][order])
    assert scene.attributes["color"] == tuple(fields["attributes"]["color"][i] for i in order)
    assert scene.attributes["size"] == tuple(fields["attributes"]["size"][i] for i in order)


def test_scene_is_the_same_whatever_the_order_of_its_objects():
    base = Scene(**scene_fields(4, object_ids=("O1", "O01", "A1", "A01")))
    for seed in range(5):
        order = random.Random(seed).sample(range(4), 4)
        shuffled = Scene(
            object_ids=tuple(base.object_ids[i] for i in order),
            positions=base.positions[order], orientations=base.orientations[order],
            extents=base.extents[order],
            attributes={a: tuple(v[i] for i in order) for a, v in base.attributes.items()})
        assert shuffled.object_ids == base.object_ids == ("A01", "A1", "O01", "O1")
        assert np.array_equal(shuffled.positions, base.positions)
        assert shuffled.attributes == base.attributes


def test_scene_copies_and_freezes_its_own_arrays():
    fields = scene_fields(3)
    positions = fields["positions"]
    before = positions.copy()
    scene = Scene(**fields)
    assert positions.flags.writeable  # the caller's array is left alone
    positions[0, 0] = 99.0
    assert np.array_equal(scene.positions, before)
    for array in (scene.positions, scene.orientations, scene.extents):
        assert not array.flags.writeable
        assert array.flags.c_contiguous and array.flags.owndata
        assert array.dtype == np.float64
    with pytest.raises(ValueError):
        scene.positions[0, 0] = 1.0


def test_scene_accepts_lists_and_fortran_arrays():
    scene = Scene(object_ids=["O1"], positions=[[0, 0, 0]], orientations=[IDENTITY],
                  extents=np.asfortranarray([[0.1, 0.2, 0.3]]), attributes={"color": ["red"]})
    assert scene.object_ids == ("O1",)
    assert scene.attributes == {"color": ("red",)}
    assert scene.extents.flags.c_contiguous


def test_empty_scene():
    scene = Scene(object_ids=(), positions=[], orientations=np.empty((0, 4)),
                  extents=np.empty((0, 3)), attributes={})
    assert scene.n_objects == 0
    assert scene.positions.shape == (0, 3) and scene.orientations.shape == (0, 4)
    assert scene.extents.shape == (0, 3)
    assert not scene.positions.flags.writeable and scene.positions.flags.c_contiguous


def test_scene_normalises_quaternions_within_tolerance():
    q = [0.0, 0.0, 0.0, 1.0 + QUATERNION_TOLERANCE / 2]
    scene = Scene(**scene_fields(1, orientations=[q]))
    assert np.linalg.norm(scene.orientations[0]) == pytest.approx(1.0, abs=1e-15)


def reject(build, *fields_and_changes, match):
    with pytest.raises(InputFormatError, match=match) as error:
        build(*fields_and_changes)
    return str(error.value)


@pytest.mark.parametrize("changes, expected", [
    ({"positions": np.zeros((3, 2))}, r"field 'positions': has shape \(3, 2\).*\(3, 3\)"),
    ({"orientations": np.zeros((3, 2))}, r"'orientations': has shape \(3, 2\).*\(3, 4\)"),
    ({"orientations": [[0, 0, 0, 0.5]] * 3}, r"length 0\.5 \(object 'O1'\).*unit"),
    ({"orientations": [IDENTITY, IDENTITY, [0, 0, 0, 0]]}, r"length 0 \(object 'O3'\)"),
    ({"extents": [[0.1] * 3, [0.1, -0.1, 0.1], [0.1] * 3]}, r"-0\.1 \(object 'O2'\).*positive"),
    ({"extents": [[0.1] * 3, [0.1] * 3, [0, 0.1, 0.1]]}, r"extents': holds 0 \(object 'O3'\)"),
    ({"extents": np.full((3, 3), 2 * COORDINATE_LIMIT)}, r"'extents': holds 2e\+06"),
    ({"positions": [[0, 0, np.nan]] * 3}, r"'positions': holds nan \(object 'O1'\).*finite"),
    ({"positions": [[0, 0, 0], [0, 0, 0], [1e308, 0, 0]]}, r"1e\+308 \(object 'O3'\).*plausible"),
    ({"positions": [["0", "0", "0"]] * 3}, r"'positions': holds <U1 values.*numbers"),
    ({"positions": [[True, False, True]] * 3}, r"'positions': holds bool values"),
    ({"positions": [[0, 0], [0, 0, 0], [0, 0, 0]]}, r"'positions': cannot be read as an array"),
    ({"object_ids": ("O1", "O2", "O1")}, r"'object_ids': 'O1' appears twice"),
    ({"object_ids": ("O1", 2, "O3")}, r"'object_ids': contains 2"),
    ({"object_ids": ("O1", "", "O3")}, r"'object_ids': contains ''"),
    ({"object_ids": "O1O"}, r"'object_ids': is str"),
    ({"object_ids": ("O1", "O\ud800", "O3")}, r"lone surrogate"),
    ({"attributes": {"color": ("red",)}}, r"attributes.color': has 1 values.*Expected 3"),
    ({"attributes": {"color": "red"}}, r"attributes.color': is str"),
    ({"attributes": {"lit": ([True], None, None)}}, r"'attributes.lit': holds \[True\] \(object 'O1'\)"),
    ({"attributes": {"size": (0.1, float("inf"), 0.1)}}, r"holds inf \(object 'O2'\).*finite"),
    ({"attributes": {"size": (0.1, 0.2, 2 * CONTINUOUS_LIMIT)}}, r"2000000000000\.0 \(object 'O3'\)"),
    ({"attributes": {"code": (1, DISCRETE_INTEGER_LIMIT + 1, 2)}}, r"integer of 54 bits \(object 'O2'\)"),
    ({"attributes": {"code": (np.int64(1), 2, 3)}},
     r"holds np.int64\(1\) \(object 'O1'\).*type NoneType, bool, float"),
    ({"attributes": {"color": ("red", "\udc00", "red")}}, r"lone surrogate \(object 'O2'\)"),
    ({"attributes": {"": (1, 2, 3)}}, r"attribute name ''"),
    ({"attributes": [("color", (1, 2, 3))]}, r"'attributes': is list"),
    ({"frame": ""}, r"'frame': is ''"),
    ({"frame": 3}, r"'frame': is 3"),
    ({"source": 3}, r"'source': is int"),
])
def test_scene_rejects_what_breaks_a_rule(changes, expected):
    message = reject(lambda: Scene(**scene_fields(3, **changes)), match=expected)
    assert message.startswith("Scene")
    message.encode("utf-8")  # printable even when the input held a lone surrogate


def test_a_two_element_quaternion_is_rejected():
    reject(lambda: Scene(**scene_fields(1, orientations=[[0.0, 1.0]])),
           match=r"orientations': has shape \(1, 2\), Expected shape \(1, 4\)|"
                 r"orientations': has shape \(1, 2\)")


def test_scene_keeps_raw_values_that_are_not_numbers():
    # A caller may test a model with them; a scene file may not hold them.
    scene = Scene(**scene_fields(2, attributes={"size": (True, float("nan")), "mark": (1, "1")}))
    assert scene.attributes["size"][0] is True and scene.attributes["mark"] == (1, "1")


def test_scene_errors_are_kfsem_errors():
    with pytest.raises(KfsemError):
        Scene(**scene_fields(2, positions=None))


# --------------------------------------------------------------------------- Demonstration


def demo_fields(m=2, ids=("A", "B"), **changes):
    n = len(ids)
    rng = np.random.default_rng(1)
    fields = {
        "name": "demo",
        "object_ids": tuple(ids),
        "ee_positions": rng.uniform(-1, 1, (m, 3)),
        "ee_orientations": np.tile([1.0, 0, 0, 0], (m, 1)),
        "gripper_closed": np.array([k % 2 == 1 for k in range(m)]),
        "positions": rng.uniform(-1, 1, (m, n, 3)),
        "orientations": np.tile(IDENTITY, (m, n, 1)),
        "extents": np.full((m, n, 3), 0.04),
        "held": None,
        "discrete": {"color": np.array([[f"c{j}" for j in range(n)]] * m, dtype=object)},
        "continuous": {"size": np.tile(np.arange(n, dtype=float) / 10 + 0.01, (m, 1))},
    }
    fields.update(changes)
    return fields


def test_demonstration_sorts_objects_along_axis_one():
    held = np.array([[False, True, False]] * 2)
    fields = demo_fields(ids=("O10", "O2", "O1"), held=held)
    demo = Demonstration(**fields)
    order = [2, 1, 0]
    assert demo.object_ids == ("O1", "O2", "O10")
    assert np.array_equal(demo.positions, fields["positions"][:, order])
    assert np.array_equal(demo.held, held[:, order])
    assert demo.discrete["color"][0].tolist() == ["c2", "c1", "c0"]
    assert np.array_equal(demo.continuous["size"], fields["continuous"]["size"][:, order])
    assert np.array_equal(demo.ee_positions, fields["ee_positions"])  # not per object


def test_demonstration_copies_and_freezes():
    fields = demo_fields()
    demo = Demonstration(**fields)
    assert fields["positions"].flags.writeable
    assert fields["discrete"]["color"].flags.writeable
    for array in (demo.positions, demo.ee_positions, demo.gripper_closed,
                  demo.discrete["color"], demo.continuous["size"]):
        assert not array.flags.writeable and array.flags.c_contiguous
    fields["positions"][0, 0, 0] = 99
    assert demo.positions[0, 0, 0] != 99


def test_demonstration_keeps_nan_as_missing_continuous_value():
    size = np.array([[0.1, np.nan], [0.1, 0.2]])
    demo = Demonstration(**demo_fields(continuous={"size": size}))
    assert demo.attribute("size", 0, 1) is None


@pytest.mark.parametrize("changes, expected", [
    ({"positions": np.zeros((2, 2, 2))}, r"'positions': has shape \(2, 2, 2\).*\(2, 2, 3\)"),
    ({"orientations": np.zeros((2, 2, 4))}, r"length 0 \(keyframe 1, object 'A'\)"),
    ({"ee_orientations": [[1, 0, 0, 0], [0, 0, 0, 2]]}, r"'ee_orientations'.*length 2 \(keyframe 2\)"),
    ({"ee_positions": np.zeros((0, 3))}, r"'ee_positions': has no keyframes"),
    ({"gripper_closed": np.array([0, 1])}, r"'gripper_closed': holds int64 values.*booleans"),
    ({"held": np.zeros((2, 3), dtype=bool)}, r"'held': has shape \(2, 3\)"),
    ({"extents": np.full((2, 2, 3), -1.0)}, r"'extents': holds -1 \(keyframe 1, object 'A'\)"),
    ({"continuous": {"size": np.array([[0.1, 0.2], [0.1, np.inf]])}},
     r"continuous.size': holds inf \(keyframe 2, object 'B'\)"),
    ({"discrete": {"color": np.array([["a", 1.5], ["a", "b"]], dtype=object)}},
     r"discrete.color': holds 1\.5 \(keyframe 1, object 'B'\)"),
    ({"discrete": {"size": np.array([["a", "b"]] * 2, dtype=object)}}, r"repeats the discrete"),
    ({"name": ""}, r"Demonstration, field 'name'"),
    ({"object_ids": ("A", "A")}, r"'object_ids': 'A' appears twice"),
])
def test_demonstration_rejects_what_breaks_a_rule(changes, expected):
    message = reject(lambda: Demonstration(**demo_fields(**changes)), match=expected)
    assert "demonstration" in message.lower()


# --------------------------------------------------------------------------- DemonstrationSet


SCHEMA = {"color": "discrete", "size": "continuous"}


def test_demonstration_set_validates():
    one = Demonstration(**demo_fields(name="one"))
    two = Demonstration(**demo_fields(name="two", ids=("X",)))
    demos = DemonstrationSet(demonstrations=[one, two], attributes=SCHEMA)
    assert demos.demonstrations == (one, two)
    assert demos.discrete_attributes == ("color",) and demos.frame == "world"


@pytest.mark.parametrize("changes, expected", [
    ({"demonstrations": ()}, r"'demonstrations': is empty"),
    ({"demonstrations": ["demo"]}, r"'demonstrations': holds a str"),
    ({"attributes": {"color": "discrete", "size": "real"}}, r"'size' the kind 'real'"),
    ({"attributes": {"color": "discrete"}}, r"demonstration 'one', field 'continuous': has \['size'\]"),
    ({"frame": ""}, r"'frame': is ''"),
])
def test_demonstration_set_rejects(changes, expected):
    fields = {"demonstrations": (Demonstration(**demo_fields(name="one")),), "attributes": SCHEMA}
    fields.update(changes)
    reject(lambda: DemonstrationSet(**fields), match=expected)


def test_demonstration_set_rejects_repeated_names():
    one = Demonstration(**demo_fields(name="one"))
    reject(lambda: DemonstrationSet(demonstrations=(one, one), attributes=SCHEMA),
           match=r"repeats the name\(s\) \['one'\]")


def test_attribute_tables_are_read_only(bundled_scene):
    scene = bundled_scene("stacking", "case1")
    with pytest.raises(TypeError):
        scene.attributes["color"] = ()  # type: ignore[index]
    assert "color" in scene.attributes
