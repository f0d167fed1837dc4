"""The search leaves its input as it was and gives one fixed order (reproduce/search.py)."""

import numpy as np
import pytest

from kfsem_csp import KfsemError, SolveStatus
from kfsem_csp.reproduce.compiler import compile_problem
from kfsem_csp.reproduce.search import check_limit, search


@pytest.fixture
def problem_of(bundled_models, bundled_scene):
    def compiled(task: str, scene: str):
        return compile_problem(bundled_models[task], bundled_scene(task, scene))

    return compiled


def test_search_leaves_the_compiledproblem_of_unchanged(problem_of):
    problem = problem_of("stacking", "two_pairs")
    before = str(problem.cp_model.proto)
    counts = (len(problem.cp_model.proto.constraints), len(problem.cp_model.proto.search_strategy))
    first = search(problem)
    second = search(problem, limit=1)
    assert str(problem.cp_model.proto) == before
    assert (len(problem.cp_model.proto.constraints),
            len(problem.cp_model.proto.search_strategy)) == counts
    assert first[1] is SolveStatus.FEASIBLE and second[1] is SolveStatus.FEASIBLE
    np.testing.assert_array_equal(second[0], first[0][:1])
    np.testing.assert_array_equal(search(problem)[0], first[0])


def test_groupings_come_in_lexicographic_order(problem_of):
    rows, status = search(problem_of("stacking", "two_pairs"))
    assert status is SolveStatus.FEASIBLE
    assert [tuple(r) for r in rows] == sorted(tuple(r) for r in rows)
    assert len({tuple(r) for r in rows}) == len(rows)


def test_an_emptied_domain_is_infeasible_without_a_solve(problem_of):
    problem = problem_of("stacking", "case1")
    assert any(v.size == 0 for v in problem.candidates.values())
    assert search(problem)[1] is SolveStatus.INFEASIBLE


def test_a_limit_stops_the_search_and_is_checked(problem_of):
    problem = problem_of("stacking", "two_pairs")
    rows, status = search(problem, limit=1)
    assert rows.shape == (1, 2) and status is SolveStatus.FEASIBLE
    assert check_limit(None) is None and check_limit(3) == 3
    for bad in (0, -1, 2.5, True, "3"):
        with pytest.raises(KfsemError, match="limit is"):
            search(problem, limit=bad)


def test_progress_is_reported_every_thousand_groupings(stacking, monkeypatch):
    from builders import cube, cylinder, scene_of

    from kfsem_csp.reproduce import search as search_module

    room = scene_of(*(obj for i in range(40) for obj in (
        cube(f"O{2 * i + 1}", "red", x=0.2 * i), cylinder(f"O{2 * i + 2}", "red", x=0.2 * i, y=0.5))))
    seen = []
    rows, status = search(compile_problem(stacking, room), progress=seen.append)
    assert status is SolveStatus.FEASIBLE and len(rows) == 1600 and seen == [1600]  # the join
    monkeypatch.setattr(search_module, "_by_propagation", lambda *args: None)  # CP-SAT's turn
    seen.clear()
    again, status = search(compile_problem(stacking, room), progress=seen.append)
    assert np.array_equal(again, rows) and seen == [1000]
