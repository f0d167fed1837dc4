"""benchmarks/bench_engine.py at its smallest: the numpy floor's answers are the library's.

The library's calls and the floor's run in-process as the script's child runs them (its
JSON lines parsed by the parent's own code), at N = 100 on every shape the script knows;
the script's checks must find no mismatch, and must find one when an answer is wrong.
Answers only, never times.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import bench_engine  # noqa: E402  (found through the line above)

ARGS = bench_engine.parse_arguments(["--quick", "--sizes", "100", "--time-limit", "60"])


def measured(shape: str) -> tuple[dict, dict]:
    """The child's header and its (series, call) -> Measured, run in this process (answers
    only: no warm-up, no repeated runs, one engine)."""
    out = io.StringIO()
    with pytest.MonkeyPatch.context() as patch, contextlib.redirect_stdout(out):
        patch.setattr(bench_engine, "warm_up", lambda *args: None)
        patch.setattr(bench_engine, "QUICK_REPEATS", 0)
        first = bench_engine.engines()[:1]  # the default: the script's runs compare all
        patch.setattr(bench_engine, "engines", lambda: first)
        bench_engine.child_kfsem(shape, 100, ARGS)
    row: dict = {}
    header = bench_engine.collect([json.loads(line) for line in out.getvalue().splitlines()],
                                  row)
    return header, row


@pytest.mark.parametrize("shape", bench_engine.all_shapes())
def test_floor_agrees_with_the_library(shape):
    header, row = measured(shape)
    for series in ("floor", *bench_engine.kfsem_series({(shape, 100): row})):
        for call in bench_engine.CALLS:
            assert bench_engine.answered(row.get((series, call))), (series, call, row)
    assert bench_engine.mismatches(shape, 100, row, header["expected"], ARGS.count_limit) == []
    assert bench_engine.check_cores(shape, 100, row) == []
    if header["expected"] is not None:  # the scene has what it was built with
        assert row[("floor", "count")].answer["count"] == header["expected"]


def test_joint_failure_scenes_fail_only_together():
    """Each constraint between the failing pairs leaves a grouping alone; the pair's
    conjunction leaves none."""
    for shape, pairs in (("sorting-joint/none", [("c2", "c4"), ("c4", "c6")]),
                         ("serving-joint/none", [("c5", "c6")])):
        model = bench_engine.load_model(bench_engine.task_of(shape))
        scene, _ = bench_engine.build_scene(shape, 100)
        floor = bench_engine.Floor(model, scene)
        constraints = bench_engine.selecting_constraints(model)
        between = {pair: [c.id for c in constraints if c.groups == pair and c.identity is None]
                   for pair in pairs}
        others = {c.id for c in constraints} - {i for ids in between.values() for i in ids}
        for pair, ids in between.items():
            assert len(ids) >= 2, pair
            for kept in ids:
                assert floor.feasible(others | {kept}), kept
            assert not floor.feasible(others | set(ids)), pair


def test_the_checks_see_a_wrong_answer():
    shape = "sorting-joint/highest"
    header, row = measured(shape)
    series = bench_engine.kfsem_series({(shape, 100): row})[0]
    row[(series, "count")].answer = {**row[(series, "count")].answer, "count": 2}
    row[(series, "solve")].answer = {"status": "infeasible", "grouping": None}
    found = bench_engine.mismatches(shape, 100, row, header["expected"], ARGS.count_limit)
    assert any("count" in line for line in found) and any("solve" in line for line in found)
    row[("floor", "count")].answer = {"status": "feasible", "count": 3}
    found = bench_engine.mismatches(shape, 100, row, header["expected"], ARGS.count_limit)
    assert any("built with 1" in line for line in found)
