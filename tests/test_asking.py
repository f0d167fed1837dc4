"""Asking the teacher: doubtful constraints, questions, answers and plausibility."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import pytest
from builders import demonstrations, pick_and_place, red_cube_document, scene_of, toy

import kfsem_csp as kf
from kfsem_csp.asking import open_doubts, with_plausibility
from kfsem_csp.learn.chance import distinct_points
from kfsem_csp.model.answers import Question, without


@pytest.fixture
def red_cubes() -> tuple[kf.DemonstrationSet, kf.TaskModel]:
    demos = kf.demonstrations_from_dict(red_cube_document())
    return demos, kf.learn(demos)


def _blue_scene() -> kf.Scene:
    return scene_of(toy("X", 0.4, -0.2, color="blue", shape="cube", size=0.04),
                    toy("Y", 0.6, 0.2, color="green", shape="cylinder", size=0.03))


def test_a_value_every_demonstration_showed_is_doubtful_with_its_chance(red_cubes):
    _, model = red_cubes
    # one object of four is red in each of three demonstrations
    assert model.doubtful["unary:c2:color"] == pytest.approx(0.25 ** 3)
    assert all(0.0 <= chance <= 1.0 for chance in model.doubtful.values())


def test_nothing_is_doubtful_when_the_threshold_asks_for_certainty(red_cubes):
    demos, _ = red_cubes
    model = kf.learn(demos, config=kf.LearningConfig(question_chance=1.0))
    assert all(chance == 1.0 for chance in model.doubtful.values())


def test_the_question_whose_answer_changes_most_comes_first(red_cubes):
    demos, model = red_cubes
    asked = kf.questions(model, demos)
    assert [q.about for q in asked][0] == "unary:c2:color"
    assert asked[0].impact > 0 and asked[0].impact >= max(q.impact for q in asked[1:])
    assert asked[0].sentence.startswith("Must c2 have color 'red'")
    assert asked[0].sentence.endswith("or was that chance (chance 0.01562)?")
    assert {q.about for q in asked} == set(open_doubts(model))


def test_no_drops_the_constraint_and_records_what_it_removed(red_cubes):
    demos, model = red_cubes
    scene = _blue_scene()
    assert not kf.solve(model, scene).feasible
    question = kf.questions(model, demos)[0]
    answered = model.answered(question, False)
    assert kf.solve(answered, scene).feasible
    assert "unary:c2:color" not in answered.doubtful
    with pytest.raises(KeyError):
        answered.constraint("unary:c2:color")
    (record,) = answered.answers
    assert record["answer"] == "no" and record["kept"] is False
    assert record["removed"]["unary"][0]["entry"]["value"] == "red"
    assert record["question"] == question.sentence


def test_yes_keeps_the_constraint_and_it_is_asked_no_more(red_cubes):
    demos, model = red_cubes
    question = kf.questions(model, demos)[0]
    kept = model.answered(question, True)
    assert kept.constraint("unary:c2:color").value == "red"
    assert "unary:c2:color" not in kept.doubtful
    assert "unary:c2:color" not in {q.about for q in kf.questions(kept, demos)}
    assert kept.answers[0]["kept"] is True and "removed" not in kept.answers[0]


def test_an_answered_model_saves_and_loads_back_equal(red_cubes, tmp_path):
    demos, model = red_cubes
    for yes in (True, False):
        answered = model.answered(kf.questions(model, demos)[0], yes)
        path = tmp_path / f"answered-{yes}.json"
        kf.save_model(answered, path)
        assert kf.load_model(path) == answered


def test_a_question_the_model_cannot_answer_is_refused_with_what_it_can(red_cubes):
    _, model = red_cubes
    with pytest.raises(kf.KfsemError, match="no constraint or situational group 'unary:c9:x'"):
        model.answered(Question(about="unary:c9:x", sentence="?", chance=1.0), True)


def test_a_scene_asks_about_the_grouping_one_doubt_alone_refuses(red_cubes):
    _, model = red_cubes
    scene = _blue_scene()
    question = kf.questions(model, scene=scene)[0]  # one doubt alone refuses it: asked first
    assert question.abouts == ("unary:c2:color",)
    assert dict(question.grouping) == {"c2": "X", "c3": "Y"}
    assert question.sentence.startswith("Would this grouping also do: c2 -> X, c3 -> Y?")
    assert kf.solve(model.answered(question, True), scene).feasible  # "it would do": dropped
    assert not kf.solve(model.answered(question, False), scene).feasible


def test_a_grouping_several_doubts_refuse_drops_them_all_on_yes_and_none_on_no(red_cubes, tmp_path):
    _, model = red_cubes
    scene = _blue_scene()
    # the roles swapped: the blue cube as the cylinder, the green cylinder as the red cube
    (swapped,) = [q for q in kf.questions(model, scene=scene) if q.also]
    assert dict(swapped.grouping) == {"c2": "Y", "c3": "X"}
    assert set(swapped.abouts) == {"unary:c2:color", "unary:c2:shape", "unary:c2:size",
                                   "unary:c3:shape", "unary:c3:size"}
    assert "5 learned constraints refuse it" in swapped.sentence
    accepted = model.answered(swapped, True)
    assert not set(swapped.abouts) & set(accepted.doubtful)
    assert {"c2": "Y", "c3": "X"} in [dict(s.assignment) for s in
                                      kf.enumerate_groupings(accepted, scene)]
    removed = accepted.answers[0]["removed"]["unary"]
    assert {f"unary:{r['group']}:{r['attribute']}" for r in removed} == set(swapped.abouts)
    refused = model.answered(swapped, False)
    assert set(swapped.abouts) <= set(refused.doubtful)  # which one matters is not known
    assert refused.answers[0]["also"] == list(swapped.also)
    assert not [q for q in kf.questions(refused, scene=scene) if q.also]  # not shown again
    for answered in (accepted, refused):
        kf.save_model(answered, tmp_path / "answered.json")
        assert kf.load_model(tmp_path / "answered.json") == answered


def test_plausibility_counts_the_readings_that_accept_each_grouping(red_cubes):
    _, model = red_cubes
    scene = scene_of(toy("R", 0.4, -0.2, color="red", shape="cube", size=0.04),
                     toy("X", 0.3, -0.3, color="blue", shape="cube", size=0.04),
                     toy("Y", 0.6, 0.2, color="green", shape="cylinder", size=0.03))
    listed = kf.plausible_groupings(model, scene)
    first = listed[0]
    assert first.assignment == {"c2": "R", "c3": "Y"}
    assert first.plausibility.accepting == first.plausibility.readings > 1
    blue = next(s for s in listed if s.assignment["c2"] == "X")
    assert "unary:c2:color" in blue.plausibility.needs
    assert blue.plausibility.share < 1.0
    assert (f"{blue.plausibility.accepting} of {blue.plausibility.readings} readings"
            in "\n".join(blue.lines(model, scene)))
    strict = with_plausibility(model, scene, kf.solve(model, scene))
    assert strict.plausibility.share == 1.0
    assert strict.to_dict()["plausibility"]["readings"] == first.plausibility.readings
    # the readings counted once, by the listed groupings, give the same
    assert with_plausibility(model, scene, kf.solve(model, scene), plausible=listed) == strict


def test_dropping_a_situational_group_leaves_a_gap_the_file_accepts(tmp_path):
    demos = kf.load_demonstrations("instances/serving/demonstrations.json")
    model = kf.learn(demos)
    group = next(about for about in model.doubtful if about in model.groups)
    question = next(q for q in kf.questions(model, demos) if q.about == group)
    dropped = model.answered(question, False)
    assert group not in dropped.groups
    assert all(group not in c.groups for c in dropped.constraints())
    path = tmp_path / "dropped.json"
    kf.save_model(dropped, path)
    assert kf.load_model(path) == dropped
    document = copy.deepcopy(dropped.to_dict())
    document["graph"]["answers"] = []
    with pytest.raises(kf.ModelFileError, match=f"no group '{group}', and no answer removed it"):
        kf.model_from_dict(document)


def test_the_model_file_refuses_a_doubt_about_nothing(red_cubes):
    _, model = red_cubes
    document = model.to_dict()
    document["graph"]["doubtful"].append({"about": "unary:c2:weight", "chance": 0.5})
    with pytest.raises(kf.ModelFileError, match="doubtful #.*'unary:c2:weight'"):
        kf.model_from_dict(document)
    document = model.to_dict()
    document["graph"]["doubtful"][0]["chance"] = 1.5
    with pytest.raises(kf.ModelFileError, match="chance"):
        kf.model_from_dict(document)


def test_the_model_file_refuses_an_answer_without_its_provenance(red_cubes):
    demos, model = red_cubes
    document = model.answered(kf.questions(model, demos)[0], False).to_dict()
    del document["graph"]["answers"][0]["removed"]
    with pytest.raises(kf.ModelFileError, match="removed"):
        kf.model_from_dict(document)
    document["graph"]["answers"][0]["removed"] = {}
    document["graph"]["answers"][0]["answer"] = "maybe"
    with pytest.raises(kf.ModelFileError, match="answer"):
        kf.model_from_dict(document)
    document["graph"]["answers"][0]["answer"] = "no"
    document["graph"]["answers"][0]["also"] = ["unary:c3:shape"]  # several, but no grouping
    with pytest.raises(kf.ModelFileError, match="records the 'grouping' they refused"):
        kf.model_from_dict(document)


def test_repeated_points_count_once_so_two_make_a_chance_line():
    b, a = distinct_points([0.04, 0.04, 0.05], [0.03, 0.0305, 0.045], tolerance=0.001)
    assert b.tolist() == [0.04, 0.05] and a.tolist() == [0.03, 0.045]


def test_a_line_from_two_distinct_sizes_is_doubtful_at_chance_one():
    sizes = [(0.04, 0.03), (0.04, 0.03), (0.05, 0.045)]
    demos = []
    for i, (cube, cylinder) in enumerate(sizes):
        objects = [toy("A", 0.4, -0.2, color="red", shape="cube", size=cube),
                   toy("B", 0.6, 0.2, color="blue", shape="cylinder", size=cylinder),
                   toy("E", 0.1, 0.4, color="green", shape="cone", size=0.02 + 0.03 * i)]
        demos.append(pick_and_place(objects, "A", "B"))
    model = kf.learn(kf.demonstrations_from_dict(demonstrations(*demos)))
    lines = [c.id for c in model.constraints() if c.kind == "linear"]
    assert lines and all(model.doubtful[line] == 1.0 for line in lines)
    assert math.isclose(model.doubtful[lines[0]], 1.0)


def test_the_learning_report_says_how_many_constraints_could_be_chance(red_cubes):
    demos, model = red_cubes
    lines = kf.learning_report(model, demos).lines()
    assert f"{len(model.doubtful)} learned constraint(s) could be chance: ask the teacher" \
        in "\n".join(lines)


def test_a_scene_asks_whether_a_doubtful_situational_group_must_be_there():
    model = kf.load_model("models/serving.json")
    scene = kf.load_scene("instances/serving/scenes/scene1.json")
    (question,) = [q for q in kf.questions(model, scene=scene) if q.about == "c5"]
    assert "there must be an object (c5) on c4's object" in question.sentence
    shown = dict(question.grouping)
    assert "c5" not in shown
    assert not kf.violations(model.answered(question, True), scene, shown)
    strict = [{g: s.assignment[g] for g in shown} for s in kf.enumerate_groupings(model, scene)]
    assert shown not in strict  # only a reading without c5 accepts it


def test_two_doubtful_situational_groups_that_only_fail_together_refuse_only_together():
    # serving's c5 (the other fruit in the picked one's box) and c6 (on the plate) are tied by equalities
    # and a line; with both doubtful, judging one must not look up the other's object
    document = kf.load_model("models/serving.json").to_dict()
    document["graph"]["doubtful"].append({"about": "c6", "chance": 0.5})
    model = kf.model_from_dict(document)
    scene = kf.load_scene("instances/serving/scenes/scene1.json")
    plausible = kf.plausible_groupings(model, scene)
    shown = list(plausible[0].assignment)  # the groups every reading has
    assert "c5" not in shown and "c6" not in shown
    strict = [{g: s.assignment[g] for g in shown} for s in kf.enumerate_groupings(model, scene)]
    accepted_by_all = [dict(s.assignment) for s in plausible if s.plausibility.share == 1.0]
    assert strict and accepted_by_all == strict
    # the second grouping fits c5 alone and c6 alone, but not both with their equalities
    joint = [s for s in plausible if s.plausibility.together == (("c5", "c6"),)]
    assert joint and not joint[0].plausibility.needs
    assert joint[0].plausibility.accepting == joint[0].plausibility.readings * 3 // 4
    for dropped in ("c5", "c6"):
        reading = kf.enumerate_groupings(without(model, [dropped]), scene)
        assert joint[0].assignment in [{g: s.assignment[g] for g in shown} for s in reading]


def test_dropping_two_domains_as_chance_keeps_the_equality_they_implied():
    # a red cube onto a red cylinder three times: the colour domains imply "the same
    # colour", which is learned too, so a teacher who says a blue cube on a blue cylinder
    # would do drops both domains and keeps one colour for both
    demos = []
    for i in range(3):
        objects = [toy("A", 0.4, -0.2 + 0.02 * i, color="red", shape="cube", size=0.04),
                   toy("C", 0.3, -0.3, color=["blue", "green", "yellow"][i], shape="cube",
                       size=0.04),
                   toy("B", 0.6, 0.2, color="red", shape="cylinder", size=0.03),
                   toy("E", 0.7, 0.3, color=["green", "yellow", "blue"][i],
                       shape="cylinder", size=0.03)]
        demos.append(pick_and_place(objects, "A", "B"))
    model = kf.learn(kf.demonstrations_from_dict(demonstrations(*demos)))
    assert "equal:c2-c3:color" in [c.id for c in model.constraints()]
    scene = scene_of(toy("X", 0.4, -0.2, color="blue", shape="cube", size=0.04),
                     toy("Y", 0.6, 0.2, color="blue", shape="cylinder", size=0.03),
                     toy("Z", 0.7, 0.3, color="green", shape="cylinder", size=0.03))
    (shown,) = [q for q in kf.questions(model, scene=scene)
                if set(q.abouts) == {"unary:c2:color", "unary:c3:color"}]
    assert dict(shown.grouping) == {"c2": "X", "c3": "Y"}
    refined = model.answered(shown, True)
    assert [dict(s.assignment) for s in kf.enumerate_groupings(refined, scene)] == [
        {"c2": "X", "c3": "Y"}]  # not the green cylinder Z
    looser = without(model, ["unary:c2:color", "unary:c3:color", "equal:c2-c3:color"])
    assert {"c2": "X", "c3": "Z"} in [dict(s.assignment)
                                      for s in kf.enumerate_groupings(looser, scene)]


def test_dropping_a_group_in_the_middle_of_an_equality_chain_closes_it_up(tmp_path):
    # serving: the picked fruit (c2), the one next to it (c5) and the plate's (c6) are one
    # category; without c5 the picked fruit and the plate's are still of one category
    model = kf.load_model("models/serving.json")
    assert {"equal:c2-c5:category", "equal:c5-c6:category"} <= {c.id for c in model.constraints()}
    question = next(q for q in kf.questions(model) if q.about == "c5")
    dropped = model.answered(question, False)
    (link,) = [c for c in dropped.constraints() if c.kind == "equal" and c.attribute == "category"]
    assert link.groups == ("c2", "c6") and link.chain == ("c2", "c6")
    assert "equal:c2-c6:category" in dropped.doubtful  # the chain's doubt, by its first link
    assert [e["key"] for e in dropped.answers[0]["removed"]["relinked"]] == ["equal:c2-c6:category"]
    kf.save_model(dropped, tmp_path / "dropped.json")
    assert kf.load_model(tmp_path / "dropped.json") == dropped
    assert without(model, ["c5"]).constraint("equal:c2-c6:category").groups == ("c2", "c6")


def test_a_scene_question_names_the_mates_own_doubt_when_one_alone_refuses():
    """The box's lemon is green here and the plate's yellow. The grouping that picks the
    orange has its mate in the box (the lemon, of the plate fruit's kind) but for one of
    the mate's own doubts, their equal colour: the question is about that doubt, not the
    whole mate c5, which a yes would drop with its tie to the plate's fruit (any box would
    then do). Picking the lemon leaves the orange as the mate, refused by two of its doubts
    at once: that grouping still needs c5 dropped."""
    model = kf.load_model("models/serving.json")
    document = json.loads(Path("instances/serving/scenes/scene1.json").read_text())
    next(o for o in document["objects"] if o["id"] == "O4")["attributes"]["color"] = "green"
    scene = kf.scene_from_dict(document)
    assert not kf.solve(model, scene).feasible
    asked = {q.abouts: q for q in kf.questions(model, scene=scene)}
    question = asked["equal:c5-c6:color",]
    assert question.grouping["c2"] == "O5" and "c5" not in question.grouping
    assert ("c5",) in asked
    refined = model.answered(question, True)
    assert "c5" in refined.groups
    assert "equal:c5-c6:color" not in {c.id for c in refined.constraints()}
    assert [dict(s.assignment) for s in kf.enumerate_groupings(refined, scene)] == [
        {"c2": "O5", "c3": "O1", "c4": "O2", "c5": "O4", "c6": "O3"}]
