"""Operator rules (reproduce/rules.py): pins, exclusions, relaxations and a workspace.

Each rule is checked on the bundled models and scenes against what it means, computed
apart from the solver: a pinned or excluded grouping is one of the learned groupings with
the object (not) used; a workspace keeps exactly the learned groupings whose every
target (``Solution.targets``) lies inside, filtered by hand; the checker and the paper's
candidate matrix agree with the solver on the ruled model; explanations name the rule
when it is the reason, and corrections never relax one.
"""

from __future__ import annotations

import itertools
from types import MappingProxyType

import numpy as np
import pytest
from builders import cube, cylinder, demonstrations, keyframe, moved, scene_of, toy
from scipy.spatial.transform import Rotation

import kfsem_csp as kf
from kfsem_csp import (
    Box,
    KfsemError,
    ModelFileError,
    Rules,
    RulesError,
    SolveStatus,
    Sphere,
    apply_rules,
    demonstrations_from_dict,
    learn,
    model_from_dict,
    save_model,
)
from kfsem_csp.model.constraints import (
    DistinctObject,
    RangeDomain,
    SameObject,
    StoredDomain,
    StoredEdge,
    ValueDomain,
)
from kfsem_csp.reproduce.rules import (
    Excluded,
    FixedTargetOutside,
    InWorkspace,
    Pinned,
    RuledModel,
    check_scene,
)
from kfsem_csp.reproduce.scene_typing import scene_columns
from kfsem_csp.verify.candidate_matrix import reference_groupings

#: (task, scene) pairs with at least one grouping, for the checks against the learned model.
FEASIBLE = [("stacking", "two_pairs"), ("stacking", "case2"), ("stacking", "case3"),
            ("serving", "scene1"), ("sorting", "scene1"), ("figure2", "scene")]

WORKSPACES = [
    Box((0.0, -1.0, -1.0), (0.5, 1.0, 1.0)),  # the near half of the table
    Box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)),  # the left half
    Sphere((0.0, 0.0, 0.0), 0.5),  # within half a metre of the base
    Sphere((0.5, 0.0, 0.05), 0.25),
    Box((-2.0, -2.0, -2.0), (2.0, 2.0, 2.0)),  # everything
    Box((5.0, 5.0, 5.0), (6.0, 6.0, 6.0)),  # nothing
]


@pytest.fixture(scope="module")
def stacking(bundled_models):
    return bundled_models["stacking"]


@pytest.fixture(scope="module")
def two_pairs(bundled_scene):
    """Red cube O1 and red cylinder O3, yellow cube O4 and yellow cylinder O2."""
    return bundled_scene("stacking", "two_pairs")


def assignments(groupings) -> list[dict[str, str]]:
    return [solution.assignment for solution in groupings]


def ids(constraints) -> list[str]:
    return [c.id for c in constraints]


# ---------------------------------------------------------------------- the records


def test_no_rules_or_empty_rules_give_the_learned_model_itself(stacking):
    assert apply_rules(stacking, None) is stacking
    assert apply_rules(stacking, Rules()) is stacking
    assert Rules().empty and not Rules(exclude=["O1"]).empty


def test_rules_normalise_what_they_are_given_and_hash_by_value():
    rules = Rules(pins={"c3": "O2", "c2": "O4"}, exclude=["O7", "O9", "O7"],
                  relax={"equal:c2-c3:color"}, workspace=Box([0, 0, 0], [1, 1, 1]))
    assert isinstance(rules.pins, MappingProxyType) and list(rules.pins) == ["c2", "c3"]
    with pytest.raises(TypeError):
        rules.pins["c2"] = "O1"  # type: ignore[index]
    assert rules.exclude == frozenset({"O7", "O9"}) and rules.relax == frozenset(
        {"equal:c2-c3:color"})
    assert rules.workspace == Box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    same = Rules(pins={"c2": "O4", "c3": "O2"}, exclude=("O9", "O7"),
                 relax=["equal:c2-c3:color"], workspace=Box((0, 0, 0), (1, 1, 1)))
    assert rules == same and hash(rules) == hash(same) and len({rules, same}) == 1
    assert Rules(exclude="O7").exclude == frozenset({"O7"})  # one id, not its characters
    assert rules.describe() == ("pinned c2 = O4, c3 = O2; excluded O7, O9; relaxed "
                                "equal:c2-c3:color; workspace box from (0, 0, 0) to (1, 1, 1)")


def test_box_and_sphere_contain_their_boundary_and_describe_themselves():
    box = Box((0.0, -0.5, 0.0), (0.8, 0.5, 1.0))
    points = np.array([[0.4, 0.0, 0.5], [0.8, 0.5, 1.0], [0.8 + 1e-6, 0.0, 0.5],
                       [0.4, -0.6, 0.5], [0.0, -0.5, 0.0]])
    assert box.contains(points).tolist() == [True, True, False, False, True]
    assert box.contains(np.zeros((0, 3))).shape == (0,)
    assert box.describe() == "box from (0, -0.5, 0) to (0.8, 0.5, 1)"
    sphere = Sphere((0.0, 0.0, 0.0), 0.5)
    assert sphere.contains(np.array([[0.5, 0, 0], [0.3, 0.4, 0], [0.3, 0.4, 0.01]])).tolist() == [
        True, True, False]
    assert sphere.describe() == "sphere of radius 0.5 around (0, 0, 0)"


def test_rules_from_the_command_line_words():
    rules = Rules.from_text(pins=["c2=O4", " c3 = O2 "], exclude=["O7", "O9"],
                            relax=["equal:c2-c3:color"], box="0,-1,0, 0.8,1,1")
    assert rules == Rules({"c2": "O4", "c3": "O2"}, {"O7", "O9"}, {"equal:c2-c3:color"},
                          Box((0, -1, 0), (0.8, 1, 1)))
    assert Rules.from_text(sphere="0,0,0.1,0.9").workspace == Sphere((0, 0, 0.1), 0.9)
    assert Rules.from_text(pins=["c2=O4", "c2=O4"]).pins == {"c2": "O4"}
    assert Rules.from_text().empty


@pytest.mark.parametrize("words, message", [
    ({"pins": ["c2O4"]}, r"--pin 'c2O4': write GROUP=OBJECT, e\.g\. --pin c2=O4"),
    ({"pins": ["=O4"]}, "write GROUP=OBJECT"),
    ({"pins": ["c2=O4", "c2=O5"]}, "c2 is pinned twice, to O4 and to O5"),
    ({"box": "0,0,0,1,1"}, "--workspace-box '0,0,0,1,1': write 6 numbers"),
    ({"box": "0,0,0,1,1,x"}, "write 6 numbers separated by commas"),
    ({"sphere": "0,0,0"}, "--workspace-sphere '0,0,0': write 4 numbers"),
    ({"box": "0,0,0,1,1,1", "sphere": "0,0,0,1"}, "give one workspace"),
    ({"box": "1,0,0,0,1,1"}, "on x low is 1 and high is 0; swap them"),
    ({"sphere": "0,0,0,0"}, "radius is 0.0; give a positive"),
    ({"box": "0,0,nan,1,1,1"}, "every coordinate must be a finite number"),
])
def test_bad_command_line_words_say_what_to_write(words, message):
    with pytest.raises(RulesError, match=message):
        Rules.from_text(**words)


@pytest.mark.parametrize("make, message", [
    (lambda: Box((0, 0, 1), (1, 1, 0)), "on z low is 1 and high is 0; swap them"),
    (lambda: Box((0, 0), (1, 1, 1)), "box corner 'low' is \\(0, 0\\); give three numbers"),
    (lambda: Box((0, 0, float("inf")), (1, 1, 1)), "finite number"),
    (lambda: Box((0, 0, True), (1, 1, 1)), "give three numbers"),
    (lambda: Sphere((0, 0, 0), 0), "radius is 0; give a positive, finite number"),
    (lambda: Sphere((0, 0, 0), -1.0), "radius is -1.0"),
    (lambda: Sphere((0, 0, 0), float("nan")), "radius is nan"),
    (lambda: Sphere((0, 0, "a"), 1.0), "sphere centre"),
    (lambda: Rules(workspace=(0, 0, 0)), "give a kfsem_csp.Box, a kfsem_csp.Sphere or None"),
    (lambda: Rules(pins=[("c2", "O4")]), "give a dict group -> object id"),
    (lambda: Rules(pins={"c2": 4}), "both non-empty strings"),
    (lambda: Rules(exclude=["O1", 7]), "exclude holds 7; every item must be a non-empty string"),
    (lambda: Rules(relax=5), "relax is 5; give a list of ids"),
])
def test_bad_records_are_refused_on_construction(make, message):
    with pytest.raises(RulesError, match=message):
        make()


def test_rules_error_is_a_kfsem_error_exported_with_the_rules():
    assert issubclass(RulesError, KfsemError) and RulesError.__bases__ == (KfsemError,)
    for name in ("Rules", "Box", "Sphere", "apply_rules", "RulesError"):
        assert name in kf.__all__ and getattr(kf, name) is not None


# ------------------------------------------------------------------- the ruled model


def test_a_ruled_model_is_the_learned_model_with_rules(stacking):
    rules = Rules(pins={"c2": "O4"}, exclude=["O7"], relax=["equal:c2-c3:color"],
                  workspace=Sphere((0, 0, 0), 1.0))
    ruled = apply_rules(stacking, rules)
    assert isinstance(ruled, RuledModel) and ruled.learned is stacking and ruled.rules == rules
    learned_ids = [c for c in ids(stacking.constraints()) if c != "equal:c2-c3:color"]
    assert ids(ruled.constraints()) == [*learned_ids, "rule:pin:c2", "rule:exclude:c2",
                                        "rule:exclude:c3", "rule:workspace:c2",
                                        "rule:workspace:c3"]
    assert ids(ruled.rule_constraints()) == ids(ruled.constraints())[len(learned_ids):]
    with pytest.raises(KeyError):
        ruled.constraint("equal:c2-c3:color")
    assert isinstance(ruled.constraint("rule:pin:c2"), Pinned)
    assert (ruled.object_groups, ruled.keyframe_groups, ruled.groups) == (
        stacking.object_groups, stacking.keyframe_groups, stacking.groups)
    assert ruled.config == stacking.config and ruled.frame == stacking.frame
    assert ruled.graph.nodes(data=True) == stacking.graph.nodes(data=True)
    assert ids(ruled.group("c2").domains) == [*ids(stacking.group("c2").domains),
                                               "rule:pin:c2", "rule:exclude:c2",
                                               "rule:workspace:c2"]
    assert ruled.group("c2").pose == stacking.group("c2").pose
    assert "rules='pinned c2 = O4; excluded O7;" in repr(ruled)
    assert ruled == apply_rules(stacking, Rules(pins={"c2": "O4"}, exclude={"O7"},
                                                relax={"equal:c2-c3:color"},
                                                workspace=Sphere((0, 0, 0), 1.0)))
    assert ruled != stacking and stacking != ruled
    assert ruled != apply_rules(stacking, Rules(pins={"c2": "O4"}))


def test_rule_constraints_say_what_an_operator_can_act_on(stacking):
    ruled = apply_rules(stacking, Rules(pins={"c2": "O4"}, exclude=["O9", "O7"],
                                        workspace=Box((0, -0.5, 0), (0.8, 0.5, 1))))
    sentences = {c.id: c.sentence() for c in ruled.rule_constraints()}
    assert sentences == {
        "rule:pin:c2": "c2 must be O4 (pinned by the operator)",
        "rule:exclude:c2": "c2 must not be O7 or O9 (excluded by the operator)",
        "rule:exclude:c3": "c3 must not be O7 or O9 (excluded by the operator)",
        "rule:workspace:c2": "c2's target must lie in the workspace (box from (0, -0.5, 0) "
                             "to (0.8, 0.5, 1))",
        "rule:workspace:c3": "c3's target must lie in the workspace (box from (0, -0.5, 0) "
                             "to (0.8, 0.5, 1))"}
    texts = {c.id: (c.condition(), c.domain_text()) for c in ruled.rule_constraints()}
    assert texts["rule:pin:c2"] == ("id O4 (pinned)", "id = O4 (pinned)")
    assert texts["rule:exclude:c2"] == ("id not O7 or O9 (excluded)",
                                        "id not in {O7, O9} (excluded)")
    assert texts["rule:workspace:c2"] == ("its target in the workspace",
                                          "target in box from (0, -0.5, 0) to (0.8, 0.5, 1)")
    for c in ruled.rule_constraints():
        assert c.attribute == "" and c.kind == "rule" and not c.relaxable
        assert c.informative > ValueDomain.informative  # named before the learned domains
    assert [c.admits_added_object for c in ruled.rule_constraints()] == [
        False, True, True, False, False]


def test_only_identities_and_rules_are_not_relaxable():
    """corrections' old rule (pair kinds not searched for cores) picked the identities."""
    assert not SameObject.relaxable and not DistinctObject.relaxable
    assert ValueDomain.relaxable and RangeDomain.relaxable
    assert not any(k.relaxable for k in (Pinned, Excluded, InWorkspace, FixedTargetOutside))
    for kind in kf.model.constraints.edge_kinds().values():
        assert kind.relaxable == (kind.identity is None)


def test_a_ruled_model_is_not_saved(stacking, tmp_path):
    ruled = apply_rules(stacking, Rules(exclude=["O1"]))
    with pytest.raises(RulesError, match="save the learned model, not the ruled one"):
        ruled.to_dict()
    with pytest.raises(ModelFileError, match="save the learned model, not the ruled one"):
        save_model(ruled, tmp_path / "ruled.json")
    assert not (tmp_path / "ruled.json").exists()
    save_model(ruled.learned, tmp_path / "learned.json")
    assert kf.load_model(tmp_path / "learned.json") == stacking
    # A rule has no stored form at all, rather than one that refuses.
    rule = ruled.constraint("rule:exclude:c2")
    assert not isinstance(rule, (StoredDomain, StoredEdge))
    assert not any(hasattr(rule, name) for name in ("check_json", "from_json", "to_json"))


@pytest.mark.parametrize("rules, message", [
    (Rules(pins={"c9": "O1"}), "the pin c9=O1 names group c9, which the model does not have; "
                               "the groups that select an object are c2, c3"),
    (Rules(pins={"c1": "O1"}), "the pin c1=O1 names group c1, which selects no scene object; "
                               "pin one of c2, c3"),
    (Rules(relax=["equal:c2-c3:colour"]), r"cannot relax 'equal:c2-c3:colour': the model has "
                                          r"no constraint with that id \(did you mean "
                                          r"'equal:c2-c3:color'\?\); its constraints are "
                                          r"unary:c2:category, .*, distinct:c2-c3$"),
    (Rules(relax=["rule:pin:c2"]), "cannot relax 'rule:pin:c2'"),
])
def test_rules_that_do_not_fit_the_model_name_the_item_and_the_choices(stacking, rules,
                                                                       message):
    with pytest.raises(RulesError, match=message):
        apply_rules(stacking, rules)


def test_rules_apply_once_to_a_learned_model(stacking):
    ruled = apply_rules(stacking, Rules(exclude=["O1"]))
    assert apply_rules(ruled, None) is ruled and apply_rules(ruled, Rules()) is ruled
    with pytest.raises(RulesError, match=r"apply every rule at once .*model\.learned"):
        apply_rules(ruled, Rules(exclude=["O2"]))
    with pytest.raises(RulesError, match="expected kfsem_csp.Rules, got dict"):
        apply_rules(stacking, {"exclude": ["O1"]})  # type: ignore[arg-type]
    with pytest.raises(RulesError, match="rules apply to a TaskModel, got str"):
        apply_rules("model.json", Rules(exclude=["O1"]))  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ pins


def test_a_pin_chooses_the_pinned_object(stacking, two_pairs):
    assert kf.solve(stacking, two_pairs).assignment == {"c2": "O1", "c3": "O3"}
    pinned = kf.solve(apply_rules(stacking, Rules(pins={"c2": "O4"})), two_pairs)
    assert pinned.assignment == {"c2": "O4", "c3": "O2"}
    assert [t.reference for t in pinned.targets] == ["O4", "O2"]
    assert kf.solve(apply_rules(stacking, Rules(pins={"c3": "O2"})), two_pairs
                    ).assignment == {"c2": "O4", "c3": "O2"}


@pytest.mark.parametrize("task, name", FEASIBLE)
def test_each_pin_keeps_exactly_the_groupings_using_the_pinned_object(task, name,
                                                                      bundled_models,
                                                                      bundled_scene):
    model, scene = bundled_models[task], bundled_scene(task, name)
    every = assignments(kf.enumerate_groupings(model, scene))
    for group, obj in itertools.product(model.object_groups, scene.object_ids):
        ruled = apply_rules(model, Rules(pins={group: obj}))
        assert assignments(kf.enumerate_groupings(ruled, scene)) == [
            a for a in every if a[group] == obj], (group, obj)


def test_an_impossible_pin_is_named_by_the_explanation(stacking, two_pairs):
    solution = kf.solve(apply_rules(stacking, Rules(pins={"c2": "O2"})), two_pairs)  # a cylinder
    assert solution.status is SolveStatus.INFEASIBLE
    explanation = solution.explanation
    assert explanation is not None and explanation.minimal
    assert "rule:pin:c2" in ids(explanation.core)
    assert "c2 must be O2 (pinned by the operator)." in explanation.reasons
    assert {"id": "rule:pin:c2", "kind": "rule", "groups": ["c2"],
            "sentence": "c2 must be O2 (pinned by the operator)"} in explanation.to_dict()["core"]
    # The pinned cylinder is no cube: the core is the pin and one of c2's domains.
    assert len(explanation.core) == 2


def test_pinning_and_excluding_one_object_is_explained_by_both_rules(stacking, two_pairs):
    ruled = apply_rules(stacking, Rules(pins={"c2": "O4"}, exclude=["O4"]))
    explanation = kf.explain(ruled, two_pairs)
    assert explanation.status is SolveStatus.INFEASIBLE
    assert ids(explanation.core) == ["rule:pin:c2", "rule:exclude:c2"]


def test_two_groups_pinned_to_one_object_conflict_with_the_learned_identity(stacking,
                                                                            two_pairs):
    # With c3's shape and size relaxed, the yellow cube O4 fits both groups.
    rules = Rules(pins={"c2": "O4", "c3": "O4"}, relax=["unary:c3:shape", "unary:c3:size"])
    explanation = kf.explain(apply_rules(stacking, rules), two_pairs)
    assert explanation.status is SolveStatus.INFEASIBLE
    assert ids(explanation.core) == ["distinct:c2-c3", "rule:pin:c2", "rule:pin:c3"]


# ------------------------------------------------------------------------ exclusions


@pytest.mark.parametrize("task, name", FEASIBLE)
def test_excluding_an_object_removes_it_from_every_grouping(task, name, bundled_models,
                                                            bundled_scene):
    model, scene = bundled_models[task], bundled_scene(task, name)
    every = assignments(kf.enumerate_groupings(model, scene))
    for obj in scene.object_ids:
        ruled = apply_rules(model, Rules(exclude=[obj]))
        assert ids(ruled.rule_constraints()) == [f"rule:exclude:{g}" for g in model.object_groups]
        assert assignments(kf.enumerate_groupings(ruled, scene)) == [
            a for a in every if obj not in a.values()], obj


def test_excluding_the_only_candidates_is_named_by_the_explanation(stacking, two_pairs):
    solution = kf.solve(apply_rules(stacking, Rules(exclude=["O1", "O4"])), two_pairs)
    assert solution.status is SolveStatus.INFEASIBLE and solution.explanation is not None
    assert "rule:exclude:c2" in ids(solution.explanation.core)
    assert "c2 must not be O1 or O4 (excluded by the operator)." in solution.explanation.reasons


# --------------------------------------------------------------------------- relaxing


def test_relaxing_the_colour_makes_case1_feasible(stacking, bundled_scene):
    case1 = bundled_scene("stacking", "case1")
    assert not kf.solve(stacking, case1).feasible
    relaxed = apply_rules(stacking, Rules(relax=["equal:c2-c3:color"]))
    assert "equal:c2-c3:color" not in ids(relaxed.constraints())
    assert kf.solve(relaxed, case1).assignment == {"c2": "O2", "c3": "O1"}
    assert assignments(kf.enumerate_groupings(relaxed, case1)) == reference_groupings(
        relaxed, case1)


def test_relaxing_a_domain_widens_the_group(stacking, bundled_scene):
    case3 = bundled_scene("stacking", "case3")  # red torus O1, cube O2, cylinder O3
    assert assignments(kf.enumerate_groupings(stacking, case3)) == [{"c2": "O2", "c3": "O3"}]
    relaxed = apply_rules(stacking, Rules(relax=["unary:c2:shape", "unary:c2:size"]))
    assert ids(relaxed.group("c2").domains) == ["unary:c2:category", "unary:c2:instance"]
    found = assignments(kf.enumerate_groupings(relaxed, case3))
    assert found == [{"c2": "O1", "c3": "O3"}, {"c2": "O2", "c3": "O3"}]  # the torus too
    assert found == reference_groupings(relaxed, case3)


# ------------------------------------------------------------------------- workspace


@pytest.mark.parametrize("workspace", WORKSPACES, ids=lambda w: w.describe())
@pytest.mark.parametrize("task, name", FEASIBLE)
def test_a_workspace_keeps_the_groupings_whose_every_target_is_inside(task, name, workspace,
                                                                      bundled_models,
                                                                      bundled_scene):
    model, scene = bundled_models[task], bundled_scene(task, name)
    inside = [solution.assignment for solution in kf.enumerate_groupings(model, scene)
              if workspace.contains(np.array([t.position for t in solution.targets])).all()]
    ruled = apply_rules(model, Rules(workspace=workspace))
    found = kf.enumerate_groupings(ruled, scene)
    assert found.complete and assignments(found) == inside
    assert reference_groupings(ruled, scene) == inside


def turned_pairs(seed: int) -> kf.Scene:
    """Five red cubes and five red cylinders, turned every way (25 stacking groupings)."""
    rng = np.random.default_rng(seed)
    turns = Rotation.random(10, random_state=seed).as_quat()
    objects = []
    for k, turn in enumerate(turns):
        make = cube if k < 5 else cylinder
        obj = make(f"O{k + 1}", "red", float(rng.uniform(0.2, 0.9)), float(rng.uniform(-0.5, 0.5)))
        obj["pose"]["orientation"] = dict(zip("xyzw", map(float, turn)))
        objects.append(obj)
    return scene_of(*objects)


@pytest.mark.parametrize("workspace", [Box((0.2, -0.5, -1.0), (0.7, 0.5, 1.0)),
                                       Box((0.0, -1.0, 0.02), (1.0, 1.0, 1.0)),  # heights
                                       Sphere((0.5, 0.0, 0.0), 0.3)], ids=lambda w: w.describe())
def test_a_workspace_composes_targets_from_turned_objects(stacking, workspace):
    scene = turned_pairs(7)
    every = list(kf.enumerate_groupings(stacking, scene))
    inside = [s.assignment for s in every
              if workspace.contains(np.array([t.position for t in s.targets])).all()]
    assert len(every) == 25 and 0 < len(inside) < 25  # the workspace cuts the list
    ruled = apply_rules(stacking, Rules(workspace=workspace))
    assert assignments(kf.enumerate_groupings(ruled, scene)) == inside
    assert reference_groupings(ruled, scene) == inside


def test_the_workspace_mask_and_check_agree_with_the_targets(bundled_models, bundled_scene):
    for task, name in FEASIBLE:
        model, scene = bundled_models[task], bundled_scene(task, name)
        ruled = apply_rules(model, Rules(workspace=Sphere((0.5, 0.0, 0.0), 0.2)))
        columns = scene_columns(ruled, scene)
        for constraint in ruled.rule_constraints():
            assert isinstance(constraint, InWorkspace)
            pose = model.group(constraint.group).pose
            assert (constraint.position, constraint.orientation) == (pose.position,
                                                                     pose.orientation)
            mask = constraint.object_mask(columns)
            held = [constraint.holds(scene, (i,), model.config) for i in range(scene.n_objects)]
            assert mask.tolist() == held, (task, name, constraint.id)


def test_a_workspace_that_misses_every_grouping_is_named_by_the_explanation(stacking,
                                                                            two_pairs):
    # Each pair has one target on either side of y = 0.
    solution = kf.solve(apply_rules(stacking, Rules(workspace=Box((0, 0, 0), (1, 1, 1)))),
                        two_pairs)
    assert solution.status is SolveStatus.INFEASIBLE and solution.explanation is not None
    core = ids(solution.explanation.core)
    assert {"rule:workspace:c2", "rule:workspace:c3"} & set(core)
    assert any("its target in the workspace" in reason for reason in solution.explanation.reasons)


def test_the_solution_of_a_workspace_has_its_targets_inside(stacking, two_pairs):
    sphere = Sphere((0.0, 0.0, 0.0), 0.5)
    solution = kf.solve(apply_rules(stacking, Rules(workspace=sphere)), two_pairs)
    assert solution.assignment == {"c2": "O1", "c3": "O3"}
    assert sphere.contains(np.array([t.position for t in solution.targets])).all()
    far = kf.solve(apply_rules(stacking, Rules(workspace=Sphere((0.65, 0.0, 0.0), 0.25))),
                   two_pairs)
    assert far.assignment == {"c2": "O4", "c3": "O2"}


def base_frame_model() -> kf.TaskModel:
    """c2 grasps a cube; c3 releases it at (0.9, 0.5, ~0.05), away from every object."""
    demos = []
    for d, (color, size) in enumerate([("red", 0.04), ("blue", 0.05), ("green", 0.045)]):
        objects = [toy("O1", 0.3, 0.1 * d, color=color, shape="cube", size=size),
                   toy("O2", 0.6, -0.3, color="red", shape="box", size=0.1)]
        demos.append([keyframe((0.3, 0.0, 0.4), "open", objects),
                      keyframe((0.3, 0.1 * d, size / 2 + 0.01), "closed", objects),
                      keyframe((0.9, 0.5, size + 0.01), "open",
                               moved(objects, "O1", 0.9, 0.5, size / 2))])
    return learn(demonstrations_from_dict(demonstrations(*demos)))


def test_a_fixed_target_outside_the_workspace_is_named_by_the_explanation():
    model = base_frame_model()
    assert model.object_groups == ["c2"] and model.group("c3").frame == "base"
    scene = scene_of(cube("O1", "red", 0.3, 0.0), cube("O2", "blue", 0.7, 0.0))
    near = Box((0.0, -1.0, 0.0), (0.8, 1.0, 1.0))
    ruled = apply_rules(model, Rules(workspace=near))
    assert ids(ruled.rule_constraints()) == ["rule:workspace:c2", "rule:workspace:c3"]
    outside = ruled.constraint("rule:workspace:c3")
    assert isinstance(outside, FixedTargetOutside) and outside.groups == ("c2",)
    solution = kf.solve(ruled, scene)
    assert solution.status is SolveStatus.INFEASIBLE and solution.explanation is not None
    assert ids(solution.explanation.core) == ["rule:workspace:c3"]
    assert solution.explanation.reasons[0].startswith(
        "c3's fixed target (0.9, 0.5, 0.055) lies outside the workspace (box from (0, -1, 0) "
        "to (0.8, 1, 1))")
    assert kf.corrections(ruled, scene).status is SolveStatus.INFEASIBLE  # a rule: not relaxed
    assert not kf.is_valid(ruled, scene, {"c2": "O1"})
    assert kf.violations(ruled, scene, {"c2": "O1"}) == ["rule:workspace:c3"]
    # Within reach, the base-frame target adds nothing.
    wide = apply_rules(model, Rules(workspace=Box((0.0, -1.0, 0.0), (1.0, 1.0, 1.0))))
    assert ids(wide.rule_constraints()) == ["rule:workspace:c2"]
    assert kf.solve(wide, scene).assignment == {"c2": "O1"}


def test_a_fixed_target_outside_the_workspace_of_a_model_selecting_nothing_is_refused():
    document = base_frame_model().to_dict()
    for node in document["nodes"]:
        if node["id"] == "c2":
            node["frame"], node["unary"] = "base", {}
    document["edges"] = []
    document["graph"].pop("doubtful", None)  # its doubts were about the constraints removed
    model = model_from_dict(document)
    assert model.object_groups == []
    with pytest.raises(RulesError, match=r"c3's fixed target \(0\.9, 0\.5, 0\.055\) lies outside "
                                         r"the workspace .*widen the workspace"):
        apply_rules(model, Rules(workspace=Box((0, -1, 0), (0.8, 1, 1))))
    assert apply_rules(model, Rules(workspace=Sphere((0, 0, 0), 5.0))).rule_constraints() == ()


# ------------------------------------------------------- unknown objects of the scene


def test_a_pinned_or_excluded_object_the_scene_lacks_is_named_with_the_scene(stacking,
                                                                             two_pairs):
    pinned = apply_rules(stacking, Rules(pins={"c2": "O9"}))
    message = (r"the pin c2=O9 names 'O9', which scene '\S*instances/stacking/scenes/"
               r"two_pairs\.json' does not have \(its objects: O1, O2, O3, O4\); use an object "
               r"id of this scene")
    with pytest.raises(RulesError, match=message):
        kf.solve(pinned, two_pairs)
    with pytest.raises(RulesError, match=message):
        kf.is_valid(pinned, two_pairs, {"c2": "O1", "c3": "O3"})
    with pytest.raises(RulesError, match=message):
        apply_rules(stacking, Rules(pins={"c2": "O9"}), two_pairs)
    excluded = apply_rules(stacking, Rules(exclude=["O8", "O1", "O9"]))
    with pytest.raises(RulesError, match="the exclusion names 'O8' and 'O9', which scene"):
        kf.enumerate_groupings(excluded, two_pairs)
    with pytest.raises(RulesError, match="the exclusion names 'O8' and 'O9'"):
        check_scene(excluded, two_pairs)
    in_memory = scene_of(cube("O1", "red"))
    with pytest.raises(RulesError, match="which scene '<memory>' does not have"):
        kf.solve(pinned, in_memory)
    check_scene(stacking, two_pairs)  # a learned model has nothing to check


# ---------------------------------------------------------- checker, candidate matrix


def test_the_checker_and_the_candidate_matrix_agree_with_the_solver(stacking, two_pairs):
    rules = [Rules(pins={"c2": "O4"}), Rules(exclude=["O3"]), Rules(pins={"c3": "O3"},
             workspace=Sphere((0, 0, 0), 0.5)), Rules(relax=["equal:c2-c3:color"],
                                                      exclude=["O2"],
                                                      workspace=Box((0, -1, 0), (0.5, 1, 1)))]
    for rule in rules:
        ruled = apply_rules(stacking, rule)
        found = assignments(kf.enumerate_groupings(ruled, two_pairs))
        assert found == reference_groupings(ruled, two_pairs)
        for a, b in itertools.product(two_pairs.object_ids, repeat=2):
            assignment = {"c2": a, "c3": b}
            assert kf.is_valid(ruled, two_pairs, assignment) == (assignment in found), (rule, a, b)


def test_violations_name_the_broken_rules(stacking, two_pairs):
    ruled = apply_rules(stacking, Rules(pins={"c2": "O4"}, exclude=["O3"],
                                        workspace=Sphere((0, 0, 0), 0.5)))
    assert kf.violations(ruled, two_pairs, {"c2": "O4", "c3": "O2"}) == [
        "rule:workspace:c2", "rule:workspace:c3"]
    assert kf.violations(ruled, two_pairs, {"c2": "O1", "c3": "O3"}) == [
        "rule:pin:c2", "rule:exclude:c3"]


# -------------------------------------------------------------- corrections, repairs


def test_corrections_never_relax_a_rule(stacking, two_pairs):
    ruled = apply_rules(stacking, Rules(pins={"c2": "O2"}))  # the yellow cylinder
    found = kf.corrections(ruled, two_pairs, limit=5)
    assert found.status is SolveStatus.FEASIBLE and found.items
    for item in found.items:
        assert not any(c.id.startswith("rule:") for c in item.relaxed)
        assert item.solution.assignment["c2"] == "O2"  # the pin holds in every correction
        assert {"unary:c2:shape", "unary:c2:size"} <= set(ids(item.relaxed))


def test_corrections_of_a_scene_only_rules_make_infeasible_find_none(stacking, bundled_scene):
    case2 = bundled_scene("stacking", "case2")
    assert kf.solve(stacking, case2).feasible
    ruled = apply_rules(stacking, Rules(workspace=Box((5, 5, 5), (6, 6, 6))))
    found = kf.corrections(ruled, case2, limit=3)
    assert found.status is SolveStatus.INFEASIBLE and found.items == ()


def test_repairs_keep_the_pin(stacking, bundled_scene):
    case1 = bundled_scene("stacking", "case1")  # blue cube O2, green cylinder O1
    ruled = apply_rules(stacking, Rules(pins={"c2": "O2", "c3": "O1"}))
    found = kf.repairs(ruled, case1, limit=3)
    assert found.status is SolveStatus.FEASIBLE and found.items
    for repair in found.items:
        assert repair.additions == ()  # a pinned group is never given an added object
        assert repair.solution is not None
        assert repair.solution.assignment == {"c2": "O2", "c3": "O1"}
        assert kf.is_valid(ruled, repair.applied(case1), repair.solution.assignment)
    assert [c.object_id for c in found.items[0].changes] in (["O1"], ["O2"])


def test_repairs_of_a_feasible_ruled_scene_are_not_needed(stacking, two_pairs):
    found = kf.repairs(apply_rules(stacking, Rules(exclude=["O1"])), two_pairs)
    assert found.status is SolveStatus.FEASIBLE and not found.needed


def test_repairs_may_use_a_pinned_object_among_interchangeable_ones(stacking):
    scene = scene_of(cube("O1", "red", 0.4, -0.2), cube("O2", "red", 0.4, 0.0),
                     cube("O3", "red", 0.4, 0.2), cylinder("O4", "blue"))
    ruled = apply_rules(stacking, Rules(pins={"c2": "O3"}))
    found = kf.repairs(ruled, scene)
    assert found.status is SolveStatus.FEASIBLE  # O4 red, or O3 blue, is one change


def test_repairs_may_add_an_object_despite_an_exclusion(stacking, bundled_scene):
    case1 = bundled_scene("stacking", "case1")
    assert kf.repairs(stacking, case1, limit=3).status is SolveStatus.FEASIBLE
    found = kf.repairs(apply_rules(stacking, Rules(exclude=["O2"])), case1)
    assert found.status is SolveStatus.FEASIBLE  # add a green cube for c2
