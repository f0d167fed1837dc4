"""The public API one can hold in one's head, and answers that word themselves (issue 25:
"a public API users can hold in their head" and "result rendering as methods of the result
records").

The top level keeps what users call and build; the records the library answers with live
in ``kfsem_csp.results``, and their old top-level names still work for one release with a
``DeprecationWarning``.
"""

import re
import warnings
from pathlib import Path

import pytest

import kfsem_csp as kf
from kfsem_csp import results

ROOT = Path(__file__).resolve().parent.parent

#: Exported from the top level until this release; received from the library, never built.
MOVED = ("AddedObject", "AttributeChange", "Candidate", "Cores", "Correction", "Corrections",
         "Explanation", "Groupings", "LearningReport", "Reason", "Repair", "Repairs",
         "RepetitionPlan", "Solution", "Target")


def test_the_top_level_no_longer_lists_the_result_records():
    assert not set(MOVED) & set(kf.__all__)
    assert not set(MOVED) & set(dir(kf))
    assert set(MOVED) <= set(results.__all__)
    assert "SolveStatus" in kf.__all__ and kf.SolveStatus is results.SolveStatus


@pytest.mark.parametrize("name", MOVED)
def test_an_old_top_level_name_warns_and_is_the_record_of_results(name):
    with pytest.warns(DeprecationWarning, match=rf"kfsem_csp\.{name} is deprecated.*"
                                                rf"from kfsem_csp\.results import {name}"):
        found = getattr(kf, name)
    assert found is getattr(results, name)


def test_importing_an_old_name_from_the_top_level_warns_and_works():
    with pytest.warns(DeprecationWarning, match="kfsem_csp.results"):
        from kfsem_csp import Solution
    assert Solution(kf.SolveStatus.INFEASIBLE).to_dict()["status"] == "infeasible"


def test_every_use_of_an_old_name_is_told_not_only_the_first():
    for _ in range(2):
        with pytest.warns(DeprecationWarning):
            kf.Explanation  # noqa: B018


def test_the_new_home_and_the_names_kept_import_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from kfsem_csp.results import Groupings, Solution  # noqa: F401
        for name in kf.__all__:
            getattr(kf, name)


def test_an_unknown_name_is_still_an_attribute_error():
    with pytest.raises(AttributeError, match="has no attribute 'Solutions'"):
        kf.Solutions  # noqa: B018


# ---- answers that word themselves ----------------------------------------------------------

@pytest.fixture(scope="module")
def stacking():
    model = kf.load_model(ROOT / "models" / "stacking.json")
    return model, kf.load_scene(ROOT / "instances" / "stacking" / "scenes" / "two_pairs.json")


def test_the_words_of_groupings_leave_their_iteration_alone(stacking):
    model, scene = stacking
    groupings = kf.enumerate_groupings(model, scene)
    first = groupings.text()
    assert groupings.text() == first  # worded twice alike
    assert first.count(" grouping ") == len(groupings) == 2
    assert next(groupings).assignment == kf.solve(model, scene).assignment  # not consumed
    assert groupings.text() == first


def test_a_solution_s_text_is_its_lines_joined(stacking):
    model, scene = stacking
    solution = kf.solve(model, scene)
    lines = list(solution.lines(model, scene))
    assert solution.text(model, scene) == "\n".join(lines)
    assert lines[-1].startswith("    c") and "targets (" in lines[-len(solution.targets) - 1]
    assert isinstance(solution, results.Worded)


def test_every_answer_an_operator_reads_is_worded():
    for name in ("Solution", "Groupings", "RepetitionPlan", "Explanation", "Corrections",
                 "Repairs", "Cores"):
        assert issubclass(getattr(results, name), results.Worded), name


def test_docs_api_names_every_public_name_of_both_modules():
    text = (ROOT / "docs" / "api.md").read_text()
    named = set(re.findall(r"`([A-Za-z_]+)`", text))
    assert set(kf.__all__) <= named
    assert set(results.__all__) - {"SHOWN_OBJECTS"} <= named
