"""Stage 7: what a model and a scene compile to."""

import numpy as np
import pytest
from builders import scene, stacking_document, toy

from kfsem_csp import SceneError, learn
from kfsem_csp.io.inputs import demonstrations_from_dict, scene_from_dict
from kfsem_csp.reproduce.compiler import compile_problem
from kfsem_csp.reproduce.masks import MaskCache
from kfsem_csp.reproduce.scene_typing import scene_columns


@pytest.fixture(scope="module")
def model():
    return learn(demonstrations_from_dict(stacking_document()))


def four_objects():
    return scene_from_dict(scene([
        toy("O1", 0.0, 0.0, color="yellow", shape="cube", size=0.04),
        toy("O2", 0.3, 0.0, color="green", shape="cube", size=0.04),
        toy("O3", 0.0, 0.3, color="yellow", shape="cylinder", size=0.03),
        toy("O4", 0.3, 0.3, color="blue", shape="cylinder", size=0.03)]))


def test_one_variable_per_object_group_and_one_literal_per_constraint(model):
    problem = compile_problem(model, four_objects())
    proto = problem.cp_model.proto
    assert problem.groups == ("c2", "c3")
    ids = [g.constraint.id for g in problem.guards]
    assert ids == [c.id for c in model.constraints()]
    # 2 group variables, one literal per constraint, and one auxiliary holding the
    # allowed values of each unary or pairwise-mask constraint
    masked = [g for g in problem.guards if g.mask is not None]
    assert len(masked) == len(ids) - 1  # all but distinct:c2-c3
    assert len(proto.variables) == 2 + len(ids) + len(masked)
    # one CP-SAT constraint per learned constraint, each enforced by its own literal;
    # a single distinct pair needs no redundant all-different
    assert len(proto.constraints) == len(ids)
    assert not any(c.has_all_diff() for c in proto.constraints)
    literals = {g.literal.index for g in problem.guards}
    assert [list(c.enforcement_literal) for c in proto.constraints] == [
        [g.literal.index] for g in problem.guards]
    assert len(literals) == len(ids)


def test_a_constraint_no_object_meets_can_only_be_switched_off(model):
    problem = compile_problem(model, four_objects())
    size = next(g for g in problem.guards if g.constraint.id == "unary:c2:size")
    assert size.mask.tolist() == [True, True, False, False]
    nothing = scene_from_dict(scene([toy("O1", 0, 0, color="red", shape="ball", size=0.5)]))
    problem = compile_problem(model, nothing)
    shape = next(g for g in problem.guards if g.constraint.id == "unary:c2:shape")
    constraint = next(c for c in problem.cp_model.proto.constraints
                      if c.has_bool_or() and list(c.bool_or.literals) == [-shape.literal.index - 1])
    assert constraint is not None


def test_domains_are_cut_by_unary_constraints_then_arc_consistency(model):
    masks = MaskCache(model, four_objects())
    unary_only = {c.id for c in model.constraints() if c.kind == "unary"}
    problem = compile_problem(model, four_objects(), only=unary_only, masks=masks)
    assert problem.candidates["c2"].tolist() == [0, 1]  # the cubes
    assert problem.candidates["c3"].tolist() == [2, 3]  # the cylinders
    problem = compile_problem(model, four_objects(), masks=masks)
    # colour equality leaves only the yellow cube and the yellow cylinder
    assert problem.candidates["c2"].tolist() == [0]
    assert problem.candidates["c3"].tolist() == [2]
    equal = next(g for g in problem.guards if g.constraint.kind == "equal")
    assert equal.mask.tolist() == [[True]]


def test_mask_cache_slices_within_and_recomputes_outside(model):
    masks = MaskCache(model, four_objects())
    equal = model.constraint("equal:c2-c3:color")
    assert masks.pair(equal, [0, 1], [2, 3]).tolist() == [[True, False], [False, False]]
    assert masks.pair(equal, [1], [3]).tolist() == [[False]]
    everything = np.arange(4)
    assert masks.pair(equal, everything, everything).tolist() == [
        [True, False, True, False], [False, True, False, False],
        [True, False, True, False], [False, False, False, True]]


def test_a_subset_of_constraints_widens_the_domains(model):
    problem = compile_problem(model, four_objects(), only={"equal:c2-c3:color"})
    assert [g.constraint.id for g in problem.guards] == ["equal:c2-c3:color"]
    assert all(c.size == 4 for c in problem.candidates.values())
    (equal,) = problem.guards
    assert equal.mask.shape == (4, 4)
    assert equal.mask[0, 2] and equal.mask[2, 0] and not equal.mask[0, 1]


def test_cached_masks_are_sliced_to_the_same_masks(model):
    cache = MaskCache(model, four_objects())
    direct, cached = compile_problem(model, four_objects()), compile_problem(
        model, four_objects(), masks=cache)
    for a, b in zip(direct.guards, cached.guards):
        assert a.constraint.id == b.constraint.id
        assert (a.mask is None and b.mask is None) or np.array_equal(a.mask, b.mask)


def test_cliques_of_distinct_groups_get_a_redundant_all_different():
    from builders import demonstrations, pick_and_place
    demos = []
    for color in ["red", "blue", "green"]:
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=0.04),
                   toy("B", 0.6, 0.2, color=color, shape="cylinder", size=0.03),
                   toy("C", 0.2, 0.3, color="white", shape="cone", size=0.04),
                   toy("D", 0.0, -0.4, color="white", shape="disc", size=0.03)]
        demos.append(pick_and_place(objects, "A", "B") + pick_and_place(objects, "C", "D")[1:])
    model = learn(demonstrations_from_dict(demonstrations(*demos)))
    problem = compile_problem(model, four_objects())
    all_diffs = [c for c in problem.cp_model.proto.constraints if c.has_all_diff()]
    assert len(all_diffs) == 1
    (all_diff,) = all_diffs
    distinct = [g.literal.index for g in problem.guards if g.constraint.kind == "distinct_object"]
    assert sorted(all_diff.enforcement_literal) == sorted(distinct)


def test_scene_attributes_are_typed_by_the_models_schema(model):
    bad = scene([toy("O1", 0, 0, color="red", shape="cube", size=0.04)])
    bad["objects"][0]["attributes"]["size"] = "big"
    with pytest.raises(SceneError, match=r"object 'O1': attribute 'size' is 'big'"):
        scene_columns(model, scene_from_dict(bad, source="s.json"))
    columns = scene_columns(model, four_objects())
    assert columns.codes["color"].tolist() == [0, 1, 0, 2]
    assert np.allclose(columns.numbers["size"], [0.04, 0.04, 0.03, 0.03])


def test_scene_in_another_frame_is_rejected(model):
    other = scene([toy("O1", 0, 0, color="red", shape="cube", size=0.04)])
    other["frame"] = "camera"
    with pytest.raises(SceneError, match="frame 'camera'"):
        compile_problem(model, scene_from_dict(other))


