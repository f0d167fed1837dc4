"""Words for task models: a line per group and a summary (model/describe.py)."""

import networkx as nx
import pytest

from kfsem_csp import TaskModel
from kfsem_csp.model.constraints import DistinctObject
from kfsem_csp.model.describe import describe_group, model_summary


def test_a_line_for_each_kind_of_group(bundled_models):
    serving = bundled_models["serving"]
    assert describe_group(serving, "c1") == "c1: the scene before the demonstration"
    assert describe_group(serving, "c2") == (
        "c2: grasp (gripper closed) {category = fruit, size in [0, 0.1646]}")
    assert describe_group(serving, "c4").startswith("c4: situational, what c2 stands on or in {")
    assert describe_group(serving, "c5").startswith("c5: situational, what stands on or in c4 {")
    assert describe_group(serving, "c6").startswith("c6: situational, what stands on or in c3 {")


def edited(model, change):
    graph = model.graph
    change(graph)
    return TaskModel(graph)


def test_a_base_frame_group_and_a_group_without_domains(stacking):
    def base(graph):
        graph.nodes["c3"]["frame"] = "base"

    assert describe_group(edited(stacking, base), "c3") == (
        "c3: release in the robot base frame (gripper open)")

    def bare(graph):
        graph.nodes["c2"]["unary"] = {}

    assert describe_group(edited(stacking, bare), "c2") == "c2: grasp (gripper closed) {any object}"


@pytest.mark.parametrize("task", ["figure2", "serving", "sorting", "stacking"])
def test_the_summary_lists_groups_then_constraints_and_counts_distinct_pairs(bundled_models, task):
    model = bundled_models[task]
    lines = model_summary(model).splitlines()
    split = lines.index("Constraints between groups:")
    assert lines[0] == "Groups:"
    assert lines[1:split] == [f"  {describe_group(model, g)}" for g in model.groups]
    pairs = [c for c in model.constraints() if c.kind != "unary"]
    listed = [f"  {c.sentence()}" for c in pairs if c.kind != "distinct_object"]
    distinct = sum(c.kind == "distinct_object" for c in pairs)
    assert lines[split + 1:] == listed + [f"  {DistinctObject.count_line(distinct)}"]


def test_a_model_without_pair_constraints_says_none(stacking):
    bare = edited(stacking, lambda graph: graph.remove_edges_from(list(graph.edges(keys=True))))
    assert model_summary(bare).splitlines()[-2:] == ["Constraints between groups:", "  none"]
    assert isinstance(bare.graph, nx.MultiDiGraph)


def test_the_stacking_summary_reads_as_written(stacking):
    assert model_summary(stacking).splitlines()[-5:] == [
        "Constraints between groups:",
        "  c2 and c3 must have the same category", "  c2 and c3 must have the same color",
        "  c2 and c3 must have the same instance", "  1 pair of groups must be different objects"]
