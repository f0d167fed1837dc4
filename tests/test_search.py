"""Stage 8a: the search leaves its input as it was and gives one fixed order."""

from pathlib import Path

import numpy as np

from kfsem_csp import load_model, load_scene
from kfsem_csp.reproduce.compiler import compile_problem
from kfsem_csp.reproduce.search import SolveStatus, search

ROOT = Path(__file__).resolve().parent.parent


def _problem(task: str, scene: str):
    model = load_model(ROOT / "models" / f"{task}.json")
    return compile_problem(model, load_scene(ROOT / "instances" / task / "scenes" / f"{scene}.json"))


def test_search_leaves_the_compiled_problem_unchanged():
    problem = _problem("stacking", "two_pairs")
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


def test_groupings_come_in_lexicographic_order():
    rows, status = search(_problem("stacking", "two_pairs"))
    assert status is SolveStatus.FEASIBLE
    assert [tuple(r) for r in rows] == sorted(tuple(r) for r in rows)
    assert len({tuple(r) for r in rows}) == len(rows)


def test_an_emptied_domain_is_infeasible_without_a_solve():
    problem = _problem("stacking", "case1")
    assert any(v.size == 0 for v in problem.candidates.values())
    assert search(problem)[1] is SolveStatus.INFEASIBLE
