"""benchmarks/bench_asking.py at its smallest: its tables, its JSON, and its answers counted.

The benchmark is a script, not part of the library; these tests run ``--quick`` on a slice
(two teachers, two tasks) in this process and check what its figures rest on: a table per
teacher with a row per task, every run's answers within the budget and counted in the mean,
the scene-exact columns the scores of the runs, and a zero budget asking nothing. Figures
only, never times.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import bench_asking  # noqa: E402  (found through the line above)

SLICE = ["--quick", "--jobs", "1", "--teachers", "project,blind-random", "--tasks", "stacking,sorting"]


def ran(tmp_path: Path, *extra: str) -> tuple[str, dict]:
    out, path = io.StringIO(), tmp_path / "asking.json"
    with contextlib.redirect_stdout(out):
        assert bench_asking.main([*SLICE, *extra, "--json", str(path)]) == 0
    return out.getvalue(), json.loads(path.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, dict]:
    return ran(tmp_path_factory.mktemp("quick"))


def test_a_table_per_teacher_with_a_row_per_task(quick: tuple[str, dict]) -> None:
    text, document = quick
    assert text.startswith("machine: ")
    for teacher in ("project", "blind-random"):
        table = text.split(f"teacher {teacher}:\n", 1)[1].split("\n\n", 1)[0].splitlines()
        assert "exact % before" in table[0] and "answers" in table[0]
        assert [line.split("|")[1].strip() for line in table[2:]] == ["stacking", "sorting"]
    assert "teacher blind-constant:" not in text
    assert {(c["teacher"], c["task"]) for c in document["cells"]} == {
        (t, k) for t in ("project", "blind-random") for k in ("stacking", "sorting")}


def test_answers_are_counted_within_the_budget(quick: tuple[str, dict]) -> None:
    _, document = quick
    runs = document["runs"]
    assert len(runs) == 2 * 2 * 2  # teachers x tasks x quick's seeds
    assert sum(len(r["answers"]) for r in runs) > 0, "the simulated teacher answered nothing"
    for run in runs:
        assert len(run["answers"]) <= run["budget"] == 5
        for answer in run["answers"]:
            assert answer["phase"] in ("demonstrations", "scene")
            # a question about the constraint keeps it on yes; a scene's question on no
            assert answer["kept"] == (answer["yes"] if answer["phase"] == "demonstrations"
                                      else not answer["yes"])
    for cell in document["cells"]:
        mine = [r for r in runs if (r["teacher"], r["task"]) == (cell["teacher"], cell["task"])]
        counts = [len(r["answers"]) for r in mine]
        assert cell["mean_answers"] == pytest.approx(sum(counts) / len(counts))
        assert cell["max_answers"] == max(counts)
        assert cell["budget_hit"] == pytest.approx(100 * sum(c >= 5 for c in counts) / len(counts))
        for column in ("before", "after_first", "after"):
            exact = sum(r[f"exact_{column}"] for r in mine)
            assert cell[f"exact_{column}"] == pytest.approx(100 * exact / cell["scenes"])


def test_a_zero_budget_asks_nothing(tmp_path: Path) -> None:
    _, document = ran(tmp_path, "--budget", "0", "--tasks", "sorting")
    assert all(not r["answers"] for r in document["runs"])
    assert all(c["exact_after"] == c["exact_before"] and c["budget_hit"] == 100 for c in document["cells"])
