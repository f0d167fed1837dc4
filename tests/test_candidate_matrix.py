"""The paper's candidate-matrix reproduction, against the checker and brute force."""

import itertools

import networkx as nx
import numpy as np
import pytest
from builders import cube, cylinder, demonstrations, scene_of, toy
from random_tasks import place_steps, seeded_case
from scipy.spatial.transform import Rotation

from kfsem_csp import (
    KfsemError,
    LearningConfig,
    ModelFileError,
    TaskModel,
    demonstrations_from_dict,
    enumerate_groupings,
    is_valid,
    learn,
    violations,
)
from kfsem_csp.geometry import relation_matrix
from kfsem_csp.model.constraints import SpatialRelation
from kfsem_csp.reproduce.scene_typing import scene_columns
from kfsem_csp.verify.candidate_matrix import (
    candidate_objects,
    reference_groupings,
    reference_matrix,
)

IDENTITY_KINDS = ("same_object", "distinct_object")





def area(oid, y):
    return toy(oid, 0.7, y, color="red", shape="area", size=0.12)


@pytest.fixture(scope="module")
def two_on_one():
    """Two cubes of one colour, both placed on the same red area (same:c3-c5)."""
    demos = []
    for color in ["red", "blue", "green"]:
        objects = [cube("A", color), cube("B", color, y=0.0), area("T", 0.2)]
        demos.append(place_steps(objects, [("A", "T", -0.04), ("B", "T", 0.04)]))
    return learn(demonstrations_from_dict(demonstrations(*demos)))


def test_stacking_case_1_has_no_grouping(stacking):
    case1 = scene_of(cylinder("O1", "green"), cube("O2", "blue"))
    assert {g: c.tolist() for g, c in candidate_objects(stacking, case1).items()} == {
        "c2": [1], "c3": [0]}
    assert reference_groupings(stacking, case1) == []
    assert reference_matrix(stacking, case1).shape == (0, 2)


def test_stacking_case_2_gives_the_yellow_pair(stacking):
    case2 = scene_of(cube("O1", "yellow"), cube("O2", "green", y=0.0),
                     cylinder("O3", "yellow"), cylinder("O4", "blue", y=-0.1))
    assert {g: c.tolist() for g, c in candidate_objects(stacking, case2).items()} == {
        "c2": [0, 1], "c3": [2, 3]}
    assert reference_groupings(stacking, case2) == [{"c2": "O1", "c3": "O3"}]


def test_stacking_case_3_ignores_the_torus(stacking):
    case3 = scene_of(cube("O1", "red"), cylinder("O2", "red"),
                     toy("O3", 0.5, 0.0, color="red", shape="torus", size=0.04))
    assert reference_groupings(stacking, case3) == [{"c2": "O1", "c3": "O2"}]


def test_two_pairs_give_two_groupings_in_index_order(stacking):
    pairs = scene_of(cylinder("O1", "yellow"), cube("O2", "red", y=0.0),
                     cylinder("O3", "red", y=-0.1), cube("O4", "yellow"))
    assert reference_groupings(stacking, pairs) == [{"c2": "O2", "c3": "O3"},
                                                    {"c2": "O4", "c3": "O1"}]
    assert reference_matrix(stacking, pairs).tolist() == [[1, 2], [3, 0]]


def test_objects_missing_an_attribute_or_with_a_string_size_are_no_candidates(stacking):
    colourless = cube("O3", "red", y=0.0)
    del colourless["attributes"]["color"]
    textual = cube("O4", "red", y=0.1, extent=(0.04,) * 3)
    textual["attributes"]["size"] = "0.04"
    room = scene_of(cube("O1", "red"), cylinder("O2", "red"), colourless, textual)
    assert candidate_objects(stacking, room)["c2"].tolist() == [0, 2]
    assert reference_groupings(stacking, room) == [{"c2": "O1", "c3": "O2"}]


def test_an_empty_scene_has_no_grouping(stacking):
    assert reference_groupings(stacking, scene_of()) == []


def test_identity_edges_keep_one_target_and_two_pieces(two_on_one):
    assert [c.id for c in two_on_one.constraints() if c.kind == "same_object"] == ["same:c3-c5"]
    room = scene_of(cube("O1", "blue"), cube("O2", "blue", y=0.0), area("O3", 0.2),
                    area("O4", 0.4))
    with_identity = reference_groupings(two_on_one, room)
    assert with_identity == [{"c2": a, "c3": t, "c4": b, "c5": t}
                             for a, t, b in [("O1", "O3", "O2"), ("O1", "O4", "O2"),
                                             ("O2", "O3", "O1"), ("O2", "O4", "O1")]]
    as_published = reference_groupings(two_on_one, room, identity=False)
    assert len(as_published) == 16  # any cube for c2 and c4, any area for c3 and c5
    assert {"c2": "O1", "c3": "O3", "c4": "O2", "c5": "O4"} in as_published  # two areas
    assert {"c2": "O1", "c3": "O3", "c4": "O1", "c5": "O3"} in as_published  # one cube twice
    extra = [g for g in as_published if g not in with_identity]
    assert all(set(violations(two_on_one, room, g)) <= {"same:c3-c5", "distinct:c2-c4"}
               and violations(two_on_one, room, g) for g in extra)


def test_a_product_larger_than_max_rows_is_refused(stacking):
    case2 = scene_of(cube("O1", "yellow"), cube("O2", "green", y=0.0),
                     cylinder("O3", "yellow"), cylinder("O4", "blue", y=-0.1))
    with pytest.raises(KfsemError, match="max_rows=3"):
        reference_groupings(stacking, case2, max_rows=3)
    assert len(reference_groupings(stacking, case2, max_rows=4)) == 1


def without_identities(model):
    graph = nx.MultiDiGraph(model.graph)
    graph.remove_edges_from([(u, v, k) for u, v, k, kind in graph.edges(keys=True, data="kind")
                             if kind in IDENTITY_KINDS])
    return TaskModel(graph)


def brute_force(model, room):
    """Every assignment the checker's rules accept (each constraint's ``holds``, the one
    ``is_valid`` applies), each constraint judged at most once per tuple of objects."""
    groups = model.object_groups
    column = {g: k for k, g in enumerate(groups)}
    judged = [([column[g] for g in c.groups], c, {}) for c in model.constraints()]

    def holds(columns, constraint, seen, row) -> bool:
        chosen = tuple(row[k] for k in columns)
        if chosen not in seen:
            seen[chosen] = constraint.holds(room, chosen, model.config)
        return seen[chosen]

    found = [dict(zip(groups, (room.object_ids[o] for o in row)))
             for row in itertools.product(range(room.n_objects), repeat=len(groups))
             if all(holds(*item, row) for item in judged)]
    assert all(is_valid(model, room, a) for a in found)
    return found


@pytest.mark.parametrize("seed", range(40))
def test_reference_equals_brute_force_on_random_tasks(seed):
    model, room = seeded_case(seed)
    groupings = reference_groupings(model, room)
    assert all(violations(model, room, g) == [] for g in groupings)
    assert groupings == brute_force(model, room)
    published = reference_groupings(model, room, identity=False)
    assert published == brute_force(without_identities(model), room)
    assert all(g in published for g in groupings)


@pytest.fixture(scope="module")
def on_box():
    """Pick the cube standing on a white box (relation:c2-on-c4)."""
    demos = []
    for color in ["red", "blue", "green"]:
        objects = [cube("A", color, z=0.12), cylinder("T", color),
                   toy("S", 0.4, -0.2, color="white", shape="box", size=0.1)]
        demos.append(place_steps(objects, [("A", "T", 0.0)]))
    # exact geometry: no room for sensor noise, so the shadow's edge is the bound
    return learn(demonstrations_from_dict(demonstrations(*demos)), config=LearningConfig.paper())


def box_on_its_edge(cube_at):
    """A white box stood on its edge (0.1 tall, 0.02 thick along y), a cube, a far plate."""
    box = toy("O3", 0.4, -0.2, color="white", shape="box", size=0.1, extent=(0.1, 0.1, 0.02))
    box["pose"]["orientation"] = dict(zip("xyzw", Rotation.from_euler(
        "x", 90, degrees=True).as_quat().tolist()))
    plate = toy("O4", 5.0, 5.0, color="white", shape="plate", size=1.0, z=0.01,
                extent=(1.0, 1.0, 0.02))
    return scene_of(cube("O1", "blue", *cube_at[:2], z=cube_at[2]), cylinder("O2", "blue"), box,
                    plate)


@pytest.mark.parametrize("cube_at, expected", [
    ((0.4, 0.3, 0.02), []),  # on the table half a metre beside the box: not on it
    ((0.4, -0.2, 0.12), [{"c2": "O1", "c3": "O2", "c4": "O3"}]),  # on its upper edge
    ((0.4, -0.19, 0.12), [{"c2": "O1", "c3": "O2", "c4": "O3"}]),  # on the edge's rim
    ((0.4, -0.18, 0.12), []),  # beyond its 0.02 thickness
])
def test_on_a_box_stood_on_its_edge_uses_its_shadow(on_box, cube_at, expected):
    room = box_on_its_edge(cube_at)
    assert reference_groupings(on_box, room) == expected
    assert [s.assignment for s in enumerate_groupings(on_box, room)] == expected
    triple = {"c2": "O1", "c3": "O2", "c4": "O3"}
    assert violations(on_box, room, triple) == ([] if expected else ["relation:c2-on-c4"])


def test_relation_tables_are_geometrys_relation_matrix(on_box):
    room = box_on_its_edge((0.4, -0.2, 0.12))
    every = np.arange(room.n_objects)
    columns = scene_columns(on_box, room)
    for relation in ("on", "has", "next_to"):
        expected = relation_matrix(relation, room.positions, room.orientations, room.extents,
                                   every, every, on_box.config)
        table = SpatialRelation(groups=("c2", "c4"), relation=relation)
        assert np.array_equal(table.pair_mask(columns, every, every, on_box.config), expected)
    with pytest.raises(ModelFileError, match="unknown spatial relation"):
        SpatialRelation(groups=("c2", "c4"), relation="under").pair_mask(
            columns, every, every, on_box.config)
