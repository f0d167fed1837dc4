"""Compilation pass 3: domains cut by unary filters and arc consistency (reproduce/pruning.py)."""

import subprocess
import sys

import numpy as np
import pytest
from builders import cube, cylinder, scene_of, toy

from kfsem_csp.model.constraints import EqualityChain, SameObject, ValueDomain
from kfsem_csp.reproduce.compiler import selecting_constraints
from kfsem_csp.reproduce.masks import MaskCache
from kfsem_csp.reproduce.pruning import propagate
from kfsem_csp.verify.candidate_matrix import reference_groupings


def four_objects():
    """Yellow cube, green cube, yellow cylinder, blue cylinder."""
    return scene_of(toy("O1", 0.0, 0.0, color="yellow", shape="cube", size=0.04),
                    toy("O2", 0.3, 0.0, color="green", shape="cube", size=0.04),
                    toy("O3", 0.0, 0.3, color="yellow", shape="cylinder", size=0.03),
                    toy("O4", 0.3, 0.3, color="blue", shape="cylinder", size=0.03))


def pruned(model, scene, ids=None):
    constraints = [c for c in selecting_constraints(model) if ids is None or c.id in ids]
    candidates, by = propagate(tuple(model.object_groups), constraints, MaskCache(model, scene))
    return {g: c.tolist() for g, c in candidates.items()}, by


def test_unary_constraints_alone_keep_the_objects_that_pass_them(stacking):
    unary = {c.id for c in stacking.constraints() if c.kind == "unary"}
    candidates, by = pruned(stacking, four_objects(), unary)
    assert candidates == {"c2": [0, 1], "c3": [2, 3]}  # the cubes, the cylinders
    # category and instance hold for every object, and the sizes for what the shapes
    # left (the model's order: shape before size): they cut nothing
    assert by == {"unary:c2:shape", "unary:c3:shape"}


def test_arc_consistency_drops_exactly_the_objects_without_a_partner(stacking):
    candidates, by = pruned(stacking, four_objects())
    # the green cube has no green cylinder, the blue cylinder no blue cube
    assert candidates == {"c2": [0], "c3": [2]}
    assert "equal:c2-c3:color" in by and "distinct:c2-c3" not in by


def test_no_constraint_that_cut_nothing_is_named(stacking):
    _, by = pruned(stacking, four_objects(), {"unary:c2:category", "distinct:c2-c3"})
    assert by == frozenset()
    # alone, the equality cuts nothing: every object shares its colour with itself
    candidates, by = pruned(stacking, four_objects(), {"equal:c2-c3:color"})
    assert candidates == {"c2": [0, 1, 2, 3], "c3": [0, 1, 2, 3]} and by == frozenset()


def test_the_passes_repeat_until_nothing_changes(stacking):
    """The identity pass cuts b, after which the equality cuts a again, and then c."""
    room = scene_of(cube("O1", "red"), cube("O2", "blue", y=0.0), cylinder("O3", "red"),
                    cylinder("O4", "green", y=-0.1))
    constraints = [ValueDomain(groups=("a",), attribute="shape", value="cube"),
                   ValueDomain(groups=("c",), attribute="shape", value="cylinder"),
                   SameObject(groups=("b", "c")),
                   EqualityChain(groups=("a", "b"), attribute="color", chain=("a", "b"))]
    candidates, by = propagate(("a", "b", "c"), constraints, MaskCache(stacking, room))
    assert {g: c.tolist() for g, c in candidates.items()} == {"a": [0], "b": [2], "c": [2]}
    assert by == {c.id for c in constraints}


@pytest.mark.parametrize("objects", [
    [cube("O1", "red"), cylinder("O2", "red"), cube("O3", "blue"), cylinder("O4", "green")],
    [cube("O1", "red"), cube("O2", "red", y=0.0), cylinder("O3", "red")],
    [cylinder("O1", "green"), cube("O2", "blue")],
])
def test_no_object_of_a_grouping_is_ever_dropped_and_every_kept_one_has_partners(stacking,
                                                                                 objects):
    room = scene_of(*objects)
    candidates, _ = pruned(stacking, room)
    for grouping in reference_groupings(stacking, room):
        for group, oid in grouping.items():
            assert room.index_of(oid) in candidates[group]
    if all(candidates.values()):
        cache = MaskCache(stacking, room)
        for c in selecting_constraints(stacking):
            if c.kind not in ("unary", "distinct_object"):
                mask = cache.pair(c, np.array(candidates[c.source]), np.array(candidates[c.target]))
                assert mask.any(axis=1).all() and mask.any(axis=0).all(), c.id


def test_a_domain_left_without_partners_is_emptied(stacking):
    candidates, by = pruned(stacking, scene_of(cylinder("O1", "green"), cube("O2", "blue")))
    assert candidates == {"c2": [], "c3": []}  # the blue cube and the green cylinder
    assert "equal:c2-c3:color" in by


def test_pruning_needs_no_solver(root):
    """Pruning imports nothing from the CP-SAT encoding, nor ortools."""
    code = (
        "import sys\n"
        "from kfsem_csp import load_model, scene_from_dict\n"
        "from kfsem_csp.reproduce.masks import MaskCache\n"
        "from kfsem_csp.reproduce.pruning import propagate\n"
        f"model = load_model({str(root / 'models' / 'stacking.json')!r})\n"
        "toy = lambda oid, shape, size: {'id': oid, 'attributes': {'category': 'toy',\n"
        "    'instance': 'geometric', 'color': 'red', 'shape': shape, 'size': size},\n"
        "    'pose': {'position': {'x': 0.0, 'y': 0.0, 'z': 0.0},\n"
        "             'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}}\n"
        "room = scene_from_dict({'format': 'kfsem.scene/1', 'frame': 'world', 'objects': [\n"
        "    toy('O1', 'cube', 0.04), toy('O2', 'cylinder', 0.03)]})\n"
        "found, _ = propagate(('c2', 'c3'), list(model.constraints()), MaskCache(model, room))\n"
        "assert [v.tolist() for v in found.values()] == [[0], [1]], found\n"
        "loaded = [m for m in sys.modules if m.startswith('ortools')\n"
        "          or m == 'kfsem_csp.reproduce.encoding']\n"
        "assert not loaded, loaded\n")
    subprocess.run([sys.executable, "-c", code], check=True)
