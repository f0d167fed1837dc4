"""The fewest changes to a scene's attribute values that give it a grouping (reproduce/repairs.py).

Checked against brute force: on the first eight seeded random tasks whose scene (of five
objects at most) has no grouping, every single and double edit (an object's attribute set
to a value some object of the scene or the model has) is applied and judged by the
paper's candidate matrix; the fewest changes found so must be the first repair's, up to two.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from random_tasks import failing_seeds, seeded_case

from kfsem_csp import KfsemError, SolveStatus, repairs, solve
from kfsem_csp.reproduce import repairs as repairs_module
from kfsem_csp.reproduce.session import Reproduction
from kfsem_csp.verify.candidate_matrix import reference_groupings


def test_stacking_case1_has_exactly_two_one_change_repairs(bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "case1")
    found = repairs(model, scene, limit=5, additions=False)
    assert found.status is SolveStatus.FEASIBLE and found.needed
    assert [r.sentences() for r in found.items] == [
        ("if O1 had color 'blue' (it has 'green')", "then the scene has a grouping: c2 = O2, c3 = O1"),
        ("if O2 had color 'green' (it has 'blue')", "then the scene has a grouping: c2 = O2, c3 = O1")]
    for repair in found.items:  # applied and solved: the promised grouping
        assert solve(model, repair.applied(scene)).assignment == repair.solution.assignment
    assert scene.attributes["color"] == ("green", "blue")  # the scene itself is unchanged


def test_the_banana_on_the_plate_needs_coordinated_changes_found_by_optimisation(
        bundled_models, bundled_scene):
    model, scene = bundled_models["serving"], bundled_scene("serving", "banana_on_plate")
    (first,) = repairs(model, scene, additions=False).items
    assert len(first.changes) >= 2  # no single edit helps
    assert {c.object_id for c in first.changes} & {"O3", "O4"}
    assert solve(model, first.applied(scene)).assignment == first.solution.assignment


def test_a_feasible_scene_needs_no_repair(bundled_models, bundled_scene):
    found = repairs(bundled_models["stacking"], bundled_scene("stacking", "two_pairs"))
    assert found.status is SolveStatus.FEASIBLE and not found.needed and found.items == ()


def edits(model, scene):
    """(object index, attribute, value) for every attribute the model reads and every value
    an object of the scene, or a learned domain, has."""
    attributes = sorted({c.attribute for c in model.constraints()
                         if isinstance(getattr(c, "attribute", None), str)})
    for a in attributes:
        values = {v for v in scene.attributes.get(a, ()) if v is not None}
        values |= {getattr(c, name) for c in model.constraints()
                   if getattr(c, "attribute", "") == a
                   for name in ("value", "mean") if hasattr(c, name)}
        for o in range(scene.n_objects):
            for v in sorted(values, key=repr):
                if scene.attributes.get(a, (None,) * scene.n_objects)[o] != v:
                    yield o, a, v


def edited(scene, changes):
    columns = {a: list(v) for a, v in scene.attributes.items()}
    for o, a, v in changes:
        columns.setdefault(a, [None] * scene.n_objects)[o] = v
    return dataclasses.replace(scene, attributes={a: tuple(v) for a, v in columns.items()})


def fewest_edits(model, scene, most=2):
    options = list(edits(model, scene))
    for size in range(1, most + 1):
        for changes in itertools.combinations(options, size):
            if len({(o, a) for o, a, _ in changes}) == size and reference_groupings(
                    model, edited(scene, changes)):
                return size
    return None


@pytest.mark.parametrize("seed", failing_seeds(8, most_objects=5))
def test_the_fewest_changes_agree_with_brute_force_over_single_and_double_edits(seed):
    model, scene = seeded_case(seed)
    found = repairs(model, scene, additions=False)
    expected = fewest_edits(model, scene)
    if expected is None:  # no edit of one or two values helps: none or more are needed
        assert found.status is SolveStatus.INFEASIBLE or len(found.items[0].changes) > 2
        return
    (first,) = found.items
    assert len(first.changes) == expected
    assert solve(model, first.applied(scene)).assignment == first.solution.assignment


def test_many_interchangeable_objects_are_stood_for_by_their_first_ids(bundled_models):
    """Objects that nothing relates and that have the same values stand for each other: a
    repair changes one of the first two (one per group) of its kind, and the list is in
    id order."""
    from builders import cube, cylinder, scene_of

    model = bundled_models["stacking"]
    crowd = scene_of(*(cube(f"O{k}", "blue", y=0.1 * k) for k in range(1, 6)),
                     *(cylinder(f"O{k}", "green", y=0.1 * k) for k in range(6, 11)))
    found = repairs(model, crowd, limit=5, additions=False).items  # 4 of one change, then 2
    assert fewest_edits(model, crowd, 1) == 1
    assert [(r.cost, [(c.object_id, c.wanted) for c in r.changes]) for r in found[:4]] == [
        (1, [("O1", "green")]), (1, [("O2", "green")]), (1, [("O6", "blue")]),
        (1, [("O7", "blue")])]
    assert found[4].cost == 2
    for repair in found:
        assert solve(model, repair.applied(crowd)).assignment == repair.solution.assignment


def test_a_missing_cylinder_or_cube_is_an_object_to_add(bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "case1")
    found = repairs(model, scene, limit=4).items
    assert [r.cost for r in found] == [1, 1, 2, 2]  # one changed value, then an added object
    added = [r.additions[0] for r in found[2:]]
    assert [dict(a.attributes)["shape"] for a in added] == ["cylinder", "cube"]
    assert [dict(a.attributes)["color"] for a in added] == ["blue", "green"]  # the partner's
    assert all(a.placed is None and a.object_id == "added1" for a in added)
    for repair in found:
        repaired = repair.applied(scene)
        assert repaired.n_objects == scene.n_objects + len(repair.additions)
        assert solve(model, repaired).assignment == repair.solution.assignment
    assert scene.n_objects == 2  # the scene itself is unchanged


def test_a_fruit_like_its_neighbour_on_the_plate_is_the_cheapest_repair_of_the_banana(
        bundled_models, bundled_scene):
    model, scene = bundled_models["serving"], bundled_scene("serving", "banana_on_plate")
    (first,) = repairs(model, scene).items
    assert first.changes == () and first.cost == 2
    (fruit,) = first.additions
    # the plate's fruit must be of the kind lying next to the picked one (c5): the lemon
    # and the orange are next to each other, so either pick gives a repair of cost 2
    neighbour = first.solution.assignment["c5"]
    assert dict(fruit.attributes)["instance"] == scene.attributes["instance"][
        scene.index_of(neighbour)] in ("lemon", "orange")
    assert fruit.placed == "on"
    assert fruit.partner == first.solution.assignment["c3"]  # put on the plate
    assert first.solution.assignment["c6"] == fruit.object_id
    assert "were added on" in first.sentences()[0]
    assert solve(model, first.applied(scene)).assignment == first.solution.assignment


def test_additions_can_be_priced_out_and_the_price_is_checked(bundled_models, bundled_scene):
    model, scene = bundled_models["serving"], bundled_scene("serving", "banana_on_plate")
    (first,) = repairs(model, scene, addition_cost=10).items
    assert first.additions == () and first.cost == len(first.changes) == 3
    with pytest.raises(KfsemError, match="addition_cost is 0"):
        repairs(model, scene, addition_cost=0)


@pytest.mark.parametrize("seed", failing_seeds(8))
def test_each_repair_with_additions_gives_its_grouping_and_costs_no_more_than_edits(seed):
    model, scene = seeded_case(seed)
    found = repairs(model, scene, limit=3)
    edits_only = repairs(model, scene, additions=False)
    if edits_only.items:
        assert found.items and found.items[0].cost <= edits_only.items[0].cost
    assert [r.cost for r in found.items] == sorted(r.cost for r in found.items)
    for repair in found.items:
        assert repair.cost == len(repair.changes) + 2 * len(repair.additions)
        repaired = repair.applied(scene)
        assert solve(model, repaired).assignment == repair.solution.assignment
        assert reference_groupings(model, repaired)[0] == repair.solution.assignment


def test_an_added_object_is_written_as_a_scene_file_object(bundled_models, bundled_scene):
    from kfsem_csp import scene_from_dict

    model, scene = bundled_models["serving"], bundled_scene("serving", "banana_on_plate")
    (first,) = repairs(model, scene).items
    (added,) = first.to_dict()["additions"]
    assert added["placed"] == "on" and added["partner"] == first.solution.assignment["c3"]
    entry = {k: added[k] for k in ("id", "pose", "extent", "attributes")}
    alone = scene_from_dict({"format": "kfsem.scene/1", "objects": [entry]})
    assert alone.object_ids == (added["id"],)  # the scene loader reads it as it is


def spread_serving(boxes, seed, fruits=1, served="lemon"):
    """A fruit (a lemon) on a plate, and boxes a metre apart holding ``fruits`` random
    fruits each, touching: with one a box no fruit is next to another, so no grouping
    (the next-to relation fails)."""
    from builders import pose, scene_of

    def box(oid, x, y, z, extent, **attributes):
        return {"id": oid, "pose": pose(x, y, z), "attributes": attributes,
                "extent": dict(zip("xyz", extent))}

    rng = np.random.default_rng(seed)
    sphere = {"category": "fruit", "shape": "sphere", "size": 0.05}
    objects = [box("O1", 0.5, 0.3, 0.01, (0.26, 0.26, 0.02), category="kitchen tool",
                   instance="plate", color="green", shape="rectangle", size=0.26),
               box("O2", 0.5, 0.3, 0.045, (0.05,) * 3, **sphere, instance=served,
                   color=served)]
    for b in range(boxes):
        x, y = 2.0 + b % 5, 2.0 + b // 5
        objects.append(box(f"O{len(objects) + 1}", x, y, 0.04, (0.21, 0.15, 0.08),
                           category="furniture", instance="box", color="light brown",
                           shape="rectangle", size=0.21))
        for f in range(fruits):
            fruit = str(rng.choice(["lemon", "apple", "orange"]))
            objects.append(box(f"O{len(objects) + 1}", x - 0.08 + 0.04 * f, y, 0.035,
                               (0.05,) * 3, **sphere, instance=fruit, color=fruit))
    return scene_of(*objects)


def test_interchangeable_boxes_of_fruit_are_stood_for_by_their_first_ids(bundled_models):
    """A box and its fruit are related (on), so they were all kept; clusters that map onto
    each other, attributes and relations alike, now stand for each other: at most one per
    group (six) of each of the three kinds of fruit, and the plate with its lemon."""
    model = bundled_models["serving"]
    scene = spread_serving(40, seed=1)
    found = repairs(model, scene)
    assert found.status is SolveStatus.FEASIBLE and found.items[0].cost == 2  # a lemon added
    session = Reproduction(model, scene)
    problem = repairs_module._RepairProblem(model, session.masks(), True, 2)
    assert problem.pool.size <= 2 + 2 * 6 * 3 < scene.n_objects
    assert problem.pool.tolist() == sorted(problem.pool.tolist())


def full_pool(monkeypatch, *args, **kwargs):
    """The repairs with every object in the model (no cluster compared)."""
    with monkeypatch.context() as patch:
        patch.setattr(repairs_module, "COMPARED_CLUSTER", 0)
        return repairs(*args, **kwargs)


@pytest.mark.parametrize("seed", range(6))
def test_standing_in_clusters_cost_what_every_object_costs(seed, bundled_models, monkeypatch):
    model = bundled_models["serving"]
    scene = spread_serving(3 + seed, seed)
    reduced, everything = (repairs(model, scene, limit=2),
                           full_pool(monkeypatch, model, scene, limit=2))
    assert reduced.status is everything.status is SolveStatus.FEASIBLE
    assert [r.cost for r in reduced.items] == [r.cost for r in everything.items]
    for repair in reduced.items:
        assert solve(model, repair.applied(scene)).assignment == repair.solution.assignment


@pytest.mark.parametrize("seed", failing_seeds(6))
def test_standing_in_clusters_cost_what_every_object_costs_on_random_tasks(seed, monkeypatch):
    model, scene = seeded_case(seed)
    reduced, everything = (repairs(model, scene, limit=2),
                           full_pool(monkeypatch, model, scene, limit=2))
    assert reduced.status is everything.status
    assert [r.cost for r in reduced.items] == [r.cost for r in everything.items]


def staged(monkeypatch, few, *args, **kwargs):
    """The repairs with the first one looked for among ``few`` objects a group (and their
    partners), then proven."""
    with monkeypatch.context() as patch:
        patch.setattr(repairs_module, "STAGED_FROM", 0)
        patch.setattr(repairs_module, "STAGED_PER_GROUP", few)
        return repairs(*args, **kwargs)


def test_a_large_scene_s_first_repair_is_found_among_few_objects_and_proven(
        bundled_models, monkeypatch):
    """Boxes of touching fruit and a banana on the plate: CP-SAT took 12 s to find the
    cheapest repair among 1,000 objects and 0.35 s to show that nothing cheaper exists, so
    the first repair comes from the first objects and is proven over all of them."""
    model = bundled_models["serving"]
    scene = spread_serving(4, seed=2, fruits=3, served="banana")
    everything = repairs(model, scene)
    taken = []
    cheapest_from_few = repairs_module._cheapest_from_few

    def spy(*args):
        taken.append(cheapest_from_few(*args))
        return taken[-1]

    monkeypatch.setattr(repairs_module, "_cheapest_from_few", spy)
    found = staged(monkeypatch, 2, model, scene)
    assert taken and taken[0] is not None  # the repair among few objects, proven
    assert found.items == (taken[0],) and found.items[0].cost == everything.items[0].cost == 2
    assert solve(model, found.items[0].applied(scene)).assignment == \
        found.items[0].solution.assignment


@pytest.mark.parametrize("few", [0, 1, 3])
@pytest.mark.parametrize("seed", failing_seeds(5))
def test_the_first_repair_among_few_objects_costs_what_it_costs_among_all(seed, few,
                                                                          monkeypatch):
    """Proven or not (a cheaper one among all objects, or none among the few: then all
    of them are searched), the staged first repair is as cheap as the whole model's."""
    model, scene = seeded_case(seed)
    found, everything = staged(monkeypatch, few, model, scene), repairs(model, scene)
    assert found.status is everything.status
    assert [r.cost for r in found.items] == [r.cost for r in everything.items]
    for repair in found.items:
        assert solve(model, repair.applied(scene)).assignment == repair.solution.assignment


@pytest.mark.parametrize("few", [0, 1, 4])
def test_the_banana_s_first_repair_among_few_objects_costs_what_it_costs_among_all(
        few, bundled_models, bundled_scene, monkeypatch):
    model = bundled_models["serving"]
    for scene in (bundled_scene("serving", "banana_on_plate"),
                  spread_serving(3, seed=few, fruits=3, served="banana")):
        for additions in (True, False):
            found = staged(monkeypatch, few, model, scene, additions=additions)
            everything = repairs(model, scene, additions=additions)
            assert [r.cost for r in found.items] == [r.cost for r in everything.items]
