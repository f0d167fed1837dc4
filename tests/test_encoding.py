"""Compilation pass 4: the CP-SAT model, one guarded constraint each (reproduce/encoding.py)."""

import numpy as np
import pytest
from builders import demonstrations, pick_and_place, scene_of, toy

from kfsem_csp import (
    Constraint,
    ProblemTooLargeError,
    demonstrations_from_dict,
    enumerate_groupings,
    learn,
)
from kfsem_csp.reproduce import encoding
from kfsem_csp.reproduce.compiler import selecting_constraints
from kfsem_csp.reproduce.encoding import encode
from kfsem_csp.reproduce.masks import MaskCache


def four_objects():
    """Yellow cube, green cube, yellow cylinder, blue cylinder."""
    return scene_of(toy("O1", 0.0, 0.0, color="yellow", shape="cube", size=0.04),
                    toy("O2", 0.3, 0.0, color="green", shape="cube", size=0.04),
                    toy("O3", 0.0, 0.3, color="yellow", shape="cylinder", size=0.03),
                    toy("O4", 0.3, 0.3, color="blue", shape="cylinder", size=0.03))


def encoded(model, scene, constraints=None, candidates=None):
    """The encoding over unpruned domains (every object), unless ``candidates`` are given."""
    constraints = selecting_constraints(model) if constraints is None else constraints
    groups = tuple(model.object_groups)
    candidates = candidates or {g: np.arange(scene.n_objects) for g in groups}
    return encode(groups, constraints, candidates, MaskCache(model, scene))


def test_one_variable_per_group_one_literal_and_one_constraint_per_learned_constraint(stacking_lean):
    problem = encoded(stacking_lean, four_objects())
    proto = problem.cp_model.proto
    assert problem.groups == ("c2", "c3") and list(problem.variables) == ["c2", "c3"]
    ids = [g.constraint.id for g in problem.guards]
    assert ids == [c.id for c in stacking_lean.constraints()]
    # 8 domains and 1 equality (few pairs: listed) hand over allowed values through one
    # auxiliary each; distinct:c2-c3 is a plain != with no pair set
    auxiliaries = [v for v in proto.variables if v.name.startswith("allowed:")]
    assert [v.name for v in auxiliaries] == [f"allowed:{i}" for i in ids if i != "distinct:c2-c3"]
    assert [r.id for r in problem.relations if not r.has_pair_set] == ["distinct:c2-c3"]
    assert list(problem.pair_sets) == ["equal:c2-c3:color"]
    assert len(proto.variables) == 2 + len(ids) + len(auxiliaries)
    assert len(proto.constraints) == len(ids)
    assert [list(c.enforcement_literal) for c in proto.constraints] == [
        [g.literal.index] for g in problem.guards]
    assert len({g.literal.index for g in problem.guards}) == len(ids)
    assert problem.literals == [g.literal for g in problem.guards]


def test_the_domains_are_the_candidates_given(stacking):
    problem = encoded(stacking, four_objects(), candidates={"c2": np.array([0, 1, 3]),
                                                            "c3": np.array([2])})
    domains = {g: list(problem.cp_model.proto.variables[v.index].domain)
               for g, v in problem.variables.items()}
    assert domains == {"c2": [0, 1, 3, 3], "c3": [2, 2]}  # runs [0, 1] and [3, 3]


def test_a_unary_auxiliary_takes_exactly_the_objects_its_mask_allows(stacking):
    problem = encoded(stacking, four_objects())
    (guard,) = [g for g in problem.guards if g.constraint.id == "unary:c2:shape"]
    proto = problem.cp_model.proto
    aux = next(v for v in proto.variables if v.name == "allowed:unary:c2:shape")
    assert list(aux.domain) == [0, 1]


def test_a_pair_auxiliary_takes_the_flat_indices_of_the_allowed_pairs(stacking_lean):
    problem = encoded(stacking_lean, four_objects())
    (guard,) = [g for g in problem.guards if g.constraint.id == "equal:c2-c3:color"]
    aux = next(v for v in problem.cp_model.proto.variables
               if v.name == "allowed:equal:c2-c3:color")
    # yellow, green, yellow, blue: pairs (0,0) (0,2) (1,1) (2,0) (2,2) (3,3), N*a + b with N = 4
    mask = problem.pair_sets[guard.constraint.id].dense(np.arange(4), np.arange(4))
    allowed = sorted(4 * a + b for a, b in zip(*np.nonzero(mask)))
    assert allowed == [0, 2, 5, 8, 10, 15]
    assert list(aux.domain) == [0, 0, 2, 2, 5, 5, 8, 8, 10, 10, 15, 15]


def test_a_constraint_no_object_meets_can_only_be_switched_off(stacking):
    problem = encoded(stacking, scene_of(toy("O1", 0, 0, color="red", shape="ball", size=0.5)))
    (shape,) = [g for g in problem.guards if g.constraint.id == "unary:c2:shape"]
    switched_off = [c for c in problem.cp_model.proto.constraints
                    if c.has_bool_or() and list(c.bool_or.literals) == [-shape.literal.index - 1]]
    assert len(switched_off) == 1


def test_a_single_distinct_pair_gets_no_redundant_all_different(stacking):
    proto = encoded(stacking, four_objects()).cp_model.proto
    assert not any(c.has_all_diff() for c in proto.constraints)


@pytest.fixture(scope="module")
def four_pieces():
    """Two cube-on-cylinder steps: four groups, every two of them distinct objects."""
    demos = []
    for color in ["red", "blue", "green"]:
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=0.04),
                   toy("B", 0.6, 0.2, color=color, shape="cylinder", size=0.03),
                   toy("C", 0.2, 0.3, color="white", shape="cone", size=0.04),
                   toy("D", 0.0, -0.4, color="white", shape="disc", size=0.03)]
        demos.append(pick_and_place(objects, "A", "B") + pick_and_place(objects, "C", "D")[1:])
    return learn(demonstrations_from_dict(demonstrations(*demos)))


def test_a_clique_of_distinct_groups_gets_one_redundant_all_different(four_pieces):
    problem = encoded(four_pieces, four_objects())
    distinct = [g for g in problem.guards if g.constraint.kind == "distinct_object"]
    assert len(distinct) == 6  # every two of c2..c5
    (all_diff,) = [c for c in problem.cp_model.proto.constraints if c.has_all_diff()]
    assert sorted(all_diff.enforcement_literal) == sorted(g.literal.index for g in distinct)
    assert len(all_diff.all_diff.exprs) == 4


def test_three_distinct_groups_of_a_partial_set_make_a_clique_and_two_do_not(four_pieces):
    distinct = [c for c in selecting_constraints(four_pieces) if c.kind == "distinct_object"]
    triangle = [c for c in distinct if set(c.groups) <= {"c2", "c3", "c4"}]
    path = [c for c in distinct if set(c.groups) in ({"c2", "c3"}, {"c3", "c4"})]

    def all_diffs(constraints):
        proto = encoded(four_pieces, four_objects(), constraints).cp_model.proto
        return [c for c in proto.constraints if c.has_all_diff()]

    (clique,) = all_diffs(triangle)
    assert len(clique.all_diff.exprs) == 3 and len(clique.enforcement_literal) == 3
    assert all_diffs(path) == []  # c2 != c3 != c4 is no clique: c2 may be c4


def test_too_many_allowed_pairs_are_refused(stacking_lean, monkeypatch):
    monkeypatch.setattr(encoding, "MAX_ALLOWED_PAIRS", 5)
    with pytest.raises(ProblemTooLargeError,
                       match=r"'equal:c2-c3:color' allows 6 object pairs \(more than 5\)"):
        assert not encoded(stacking_lean, four_objects()).guards  # built on first use
    monkeypatch.setattr(encoding, "MAX_ALLOWED_PAIRS", 6)
    assert encoded(stacking_lean, four_objects()).guards


def test_a_constraint_of_neither_family_is_refused(stacking):
    class Loose(Constraint):
        @property
        def id(self):
            return "loose:c2"

    with pytest.raises(TypeError, match="'loose:c2' is neither"):
        encoded(stacking, four_objects(), [Loose(groups=("c2",))])


def test_the_equalities_domains_imply_share_one_table_and_change_no_grouping(stacking, stacking_lean):
    problem = encoded(stacking, four_objects())
    assert list(problem.pair_sets) == [
        "equal:c2-c3:category & equal:c2-c3:color & equal:c2-c3:instance"]
    groupings = [[dict(s.assignment) for s in enumerate_groupings(model, four_objects())]
                 for model in (stacking, stacking_lean)]
    assert groupings[0] == groupings[1] == [{"c2": "O1", "c3": "O3"}]
