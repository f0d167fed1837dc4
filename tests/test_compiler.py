"""The compiler's chain of passes: typing, masks, pruning, encoding (reproduce/compiler.py)."""

import numpy as np
import pytest
from builders import scene, scene_of, toy

from kfsem_csp import SceneError, scene_from_dict
from kfsem_csp.reproduce.compiler import compile_problem
from kfsem_csp.reproduce.masks import MaskCache


def four_objects():
    """Yellow cube, green cube, yellow cylinder, blue cylinder."""
    return scene_of(toy("O1", 0.0, 0.0, color="yellow", shape="cube", size=0.04),
                    toy("O2", 0.3, 0.0, color="green", shape="cube", size=0.04),
                    toy("O3", 0.0, 0.3, color="yellow", shape="cylinder", size=0.03),
                    toy("O4", 0.3, 0.3, color="blue", shape="cylinder", size=0.03))


def test_every_constraint_is_compiled_over_the_pruned_domains(stacking_lean):
    problem = compile_problem(stacking_lean, four_objects())
    assert [g.constraint.id for g in problem.guards] == [c.id for c in stacking_lean.constraints()]
    # colour equality leaves only the yellow cube and the yellow cylinder
    assert {g: c.tolist() for g, c in problem.candidates.items()} == {"c2": [0], "c3": [2]}
    assert "equal:c2-c3:color" in problem.pruned_by
    (equal,) = [g for g in problem.guards if g.constraint.kind == "equal"]
    # its pair set is read over the pruned domains
    pairs = problem.pair_sets[equal.constraint.id]
    assert pairs.dense(problem.candidates["c2"], problem.candidates["c3"]).tolist() == [[True]]
    assert problem.columns.scene.n_objects == 4


def test_only_compiles_a_subset_and_its_domains_are_widened_to_it(stacking):
    masks = MaskCache(stacking, four_objects())
    unary_only = {c.id for c in stacking.constraints() if c.kind == "unary"}
    problem = compile_problem(stacking, four_objects(), only=unary_only, masks=masks)
    assert {g.constraint.id for g in problem.guards} == unary_only
    assert {g: c.tolist() for g, c in problem.candidates.items()} == {"c2": [0, 1], "c3": [2, 3]}
    problem = compile_problem(stacking, four_objects(), only={"equal:c2-c3:color"}, masks=masks)
    assert [g.constraint.id for g in problem.guards] == ["equal:c2-c3:color"]
    assert all(c.size == 4 for c in problem.candidates.values())
    (equal,) = problem.guards
    mask = problem.pair_sets[equal.constraint.id].dense(np.arange(4), np.arange(4))
    assert mask[0, 2] and mask[2, 0] and not mask[0, 1]


def test_a_shared_cache_gives_the_masks_a_fresh_compilation_gives(stacking):
    cache = MaskCache(stacking, four_objects())
    compile_problem(stacking, four_objects(), only={"equal:c2-c3:color"}, masks=cache)
    direct = compile_problem(stacking, four_objects())
    cached = compile_problem(stacking, four_objects(), masks=cache)
    assert [g.constraint.id for g in direct.guards] == [g.constraint.id for g in cached.guards]
    assert list(direct.pair_sets) == list(cached.pair_sets)
    every = np.arange(4)
    for i in direct.pair_sets:
        assert np.array_equal(direct.pair_sets[i].dense(every, every),
                              cached.pair_sets[i].dense(every, every))


def test_a_scene_in_another_frame_is_rejected(stacking):
    other = scene([toy("O1", 0, 0, color="red", shape="cube", size=0.04)])
    other["frame"] = "camera"
    with pytest.raises(SceneError, match="frame 'camera'"):
        compile_problem(stacking, scene_from_dict(other))
