"""Propagation search (reproduce/propagation_search.py) equals CP-SAT's, on random tasks.

The depth-first search must give CP-SAT's first grouping and the join CP-SAT's whole
enumeration, row for row, in the same order; when either gives up, CP-SAT answers.
"""

import dataclasses

import numpy as np
import pytest
from test_properties import clean_case, infeasible_case, search_needed_case

from kfsem_csp import enumerate_groupings, solve
from kfsem_csp.reproduce import propagation_search
from kfsem_csp.reproduce import search as search_module
from kfsem_csp.reproduce.compiler import compile_problem
from kfsem_csp.reproduce.propagation_search import Undecided, all_groupings, first_grouping
from kfsem_csp.reproduce.search import search
from kfsem_csp.verify.candidate_matrix import reference_groupings

SEEDS = range(60)


def cp_sat_rows(problem, limit=None):
    """CP-SAT's groupings of a compiled problem (its search model)."""
    return search(problem, limit=limit, engine="cp-sat")[0]


@pytest.mark.parametrize("seed", SEEDS)
def test_the_join_lists_cp_sat_s_enumeration_in_its_order(seed):
    model, scene = clean_case(seed)
    problem = compile_problem(model, scene)
    joined = all_groupings(problem)
    assert np.array_equal(joined, cp_sat_rows(problem))
    assert [tuple(r) for r in joined.tolist()] == [
        tuple(scene.object_ids.index(o) for o in assignment.values())
        for assignment in reference_groupings(model, scene)] or not model.object_groups


@pytest.mark.parametrize("seed", SEEDS)
def test_the_join_s_first_rows_are_cp_sat_s_first_rows(seed):
    """With a limit the join lists the first group's candidates a block at a time: the same
    rows, in the same order, as the whole join cut short and CP-SAT's limited enumeration."""
    model, scene = clean_case(seed)
    problem = compile_problem(model, scene)
    every = all_groupings(problem)
    for limit in (1, 2, 3, 7, len(every), len(every) + 5):
        assert np.array_equal(all_groupings(problem, limit=limit), every[:limit])
    assert np.array_equal(all_groupings(problem, limit=3), cp_sat_rows(problem, limit=3))


@pytest.mark.parametrize("seed", SEEDS)
def test_depth_first_gives_cp_sat_s_first_grouping(seed):
    model, scene = clean_case(seed)
    problem = compile_problem(model, scene)
    row = first_grouping(problem)
    expected = cp_sat_rows(problem, limit=1)
    if row is None:
        assert expected.shape[0] == 0
    else:
        assert expected.tolist() == [row.tolist()]


@pytest.mark.parametrize("seed", SEEDS)
def test_depth_first_on_candidates_cut_afterwards_gives_the_first_grouping_left(seed):
    """A repetition plan searches candidates it has cut since compiling (the objects
    repetitions took), which arc consistency has not seen: the first grouping must still be
    the first of all groupings that use only the candidates left."""
    model, scene = clean_case(seed)
    problem = compile_problem(model, scene)
    every = all_groupings(problem)
    rng = np.random.default_rng(seed)
    for _ in range(4):
        left = {g: c[rng.random(c.size) < 0.7] for g, c in problem.candidates.items()}
        allowed = np.ones(len(every), dtype=bool)
        for k, g in enumerate(problem.groups):
            allowed &= np.isin(every[:, k], left[g])
        row = first_grouping(dataclasses.replace(problem, candidates=left))
        if allowed.any():
            assert row is not None and row.tolist() == every[allowed][0].tolist()
        else:
            assert row is None


@pytest.mark.parametrize("kind", ["infeasible", "search"])
@pytest.mark.parametrize("seed", range(20))
def test_propagation_proves_or_gives_up_on_scenes_without_a_grouping(kind, seed):
    """Scenes with no grouping, also those arc consistency alone cannot decide."""
    model, scene = (infeasible_case if kind == "infeasible" else search_needed_case)(seed)
    problem = compile_problem(model, scene)
    try:
        assert first_grouping(problem) is None
    except Undecided:  # pragma: no cover - then CP-SAT decides, checked below
        pass
    assert all_groupings(problem).shape[0] == 0
    assert search(problem, limit=1)[0].shape[0] == 0


def test_a_search_past_its_budget_gives_up(stacking):
    from builders import cube, cylinder, scene_of

    # 30 red cubes and one blue cylinder: every cube is a dead end once chosen
    room = scene_of(*(cube(f"O{i}", "red", x=0.2 * i) for i in range(30)),
                    cylinder("P", "blue", y=0.5))
    problem = compile_problem(stacking, room)
    problem.candidates.update(c2=np.arange(30), c3=np.array([30]))  # as if arc consistency
    # had kept them: each cube is then tried, and refuted
    with pytest.raises(Undecided):
        first_grouping(problem, budget=5)
    assert first_grouping(problem, budget=100) is None


def test_the_join_gives_up_past_its_row_limit(stacking):
    from builders import cube, cylinder, scene_of

    room = scene_of(*(obj for i in range(10) for obj in (
        cube(f"O{i}", "red", x=0.2 * i), cylinder(f"P{i}", "red", x=0.2 * i, y=0.5))))
    problem = compile_problem(stacking, room)
    assert all_groupings(problem).shape == (100, 2)
    with pytest.raises(Undecided):
        all_groupings(problem, max_rows=50)
    # the first rows fit: blocks of the first group's candidates, each within the limit
    first = all_groupings(problem, max_rows=50, limit=25)
    assert np.array_equal(first, all_groupings(problem)[:25])
    # one cube's ten cylinders are more than 5 rows: that cube is split by its cylinders
    assert np.array_equal(all_groupings(problem, max_rows=5, limit=25), first)
    # and the public entry points still answer, through CP-SAT
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(propagation_search, "MAX_JOIN_ROWS", 50)
        assert len(enumerate_groupings(stacking, room)) == 100
    assert solve(stacking, room).feasible


def test_results_say_what_decided_them(stacking):
    from builders import cube, cylinder, scene_of

    room = scene_of(cube("O1", "red"), cylinder("O2", "red", x=0.6))
    assert solve(stacking, room).decided_by == "propagation"
    assert enumerate_groupings(stacking, room).decided_by == "propagation"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(search_module, "_by_propagation", lambda *args: None)
        solution = solve(stacking, room)
        assert solution.decided_by == "cp-sat"
        assert solution == solve(stacking, room)  # the same answer either way
    assert "decided_by" not in solution.to_dict()
