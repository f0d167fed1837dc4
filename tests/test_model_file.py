"""kfsem_csp.io.model_file: the versioned task-model file, its complete validation, save and load."""

import copy
import functools
import json
import os
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from builders import demonstrations, keyframe, moved, nested, toy
from random_tasks import random_document

from kfsem_csp import (
    ModelFileError,
    TaskModel,
    demonstrations_from_dict,
    learn,
    load_model,
    model_from_dict,
    save_model,
)
from kfsem_csp.io.model_file import NODE_CHECKS
from kfsem_csp.model.constraints import domain_kinds, edge_kinds

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("figure2", "serving", "sorting", "stacking")


@pytest.fixture
def model(stacking):
    """The stacking model learned once for the session (a TaskModel is immutable)."""
    return stacking


def bundled(task: str) -> dict:
    return json.loads((ROOT / "models" / f"{task}.json").read_text(encoding="utf-8"))


def base_frame_document() -> dict:
    """A learned model whose c3 releases the cube away from every object (frame "base")."""
    return json.loads(_base_frame_text())


@functools.lru_cache(maxsize=1)
def _base_frame_text() -> str:
    """Learned once; each test gets its own copy to change."""
    demos = []
    for d, (color, size) in enumerate([("red", 0.04), ("blue", 0.05), ("green", 0.045)]):
        objects = [toy("O1", 0.3, 0.1 * d, color=color, shape="cube", size=size),
                   toy("O2", 0.6, -0.3, color="red", shape="box", size=0.1)]
        demos.append([keyframe((0.3, 0.0, 0.4), "open", objects),
                      keyframe((0.3, 0.1 * d, size / 2 + 0.01), "closed", objects),
                      keyframe((0.9, 0.5, size + 0.01), "open",
                               moved(objects, "O1", 0.9, 0.5, size / 2))])
    return json.dumps(learn(demonstrations_from_dict(demonstrations(*demos))).to_dict())


def node(document: dict, name: str) -> dict:
    return next(n for n in document["nodes"] if n["id"] == name)


def edge(document: dict, key: str) -> dict:
    return next(e for e in document["edges"] if e["key"] == key)


def put(container, key, value) -> None:
    container[key] = value


def drop(container, key) -> None:
    del container[key]


# ------------------------------------------------------------------------ round trips


def test_round_trip_is_lossless(model, tmp_path):
    path = tmp_path / "model.json"
    save_model(model, path)
    loaded = load_model(path)
    assert loaded == model
    assert nx.utils.graphs_equal(loaded.graph, model.graph)
    assert loaded.graph.nodes["c2"] == model.graph.nodes["c2"]
    save_model(loaded, tmp_path / "again.json")
    assert (tmp_path / "again.json").read_text() == path.read_text()


@pytest.mark.parametrize("task", TASKS)
def test_bundled_models_round_trip_to_the_same_text(task, tmp_path, bundled_models):
    path = ROOT / "models" / f"{task}.json"
    loaded = bundled_models[task]
    save_model(loaded, tmp_path / "copy.json")
    assert load_model(tmp_path / "copy.json") == loaded
    assert (tmp_path / "copy.json").read_text(encoding="utf-8") == path.read_text(
        encoding="utf-8")


@pytest.mark.parametrize("seed", range(30))
def test_random_learned_models_round_trip(seed, tmp_path):
    learned = learn(demonstrations_from_dict(random_document(np.random.default_rng(seed))))
    save_model(learned, tmp_path / "m.json")
    assert load_model(tmp_path / "m.json") == learned


def test_a_base_frame_model_round_trips(tmp_path):
    learned = model_from_dict(base_frame_document())
    assert learned.group("c3").frame == "base" and learned.object_groups == ["c2"]
    save_model(learned, tmp_path / "m.json")
    assert load_model(tmp_path / "m.json") == learned


def test_nodes_in_any_file_order_load_to_a_stable_model(tmp_path, bundled_models):
    document = bundled("serving")
    document["nodes"].reverse()
    loaded = model_from_dict(document)
    assert loaded.groups == ["c1", "c2", "c3", "c4", "c5", "c6"]
    save_model(loaded, tmp_path / "m.json")
    assert load_model(tmp_path / "m.json") == loaded == bundled_models["serving"]


def test_the_model_shares_nothing_with_its_document():
    document = bundled("serving")
    low = node(document, "c2")["unary"]["size"]["low"]
    loaded = model_from_dict(document)
    node(document, "c2")["unary"]["size"]["low"] = 99.0
    document["graph"]["attributes"]["size"] = "discrete"
    assert loaded.group("c2").domain("size").low == low != 99.0
    assert loaded.attributes["size"] == "continuous"


def test_file_is_versioned_and_readable(model, tmp_path):
    path = tmp_path / "model.json"
    save_model(model, path)
    text = path.read_text()
    assert json.loads(text)["format"] == "kfsem.model/1"
    assert '"shape": {' in text and '"values": ["cube", "cube", "cube"]' in text


def test_graph_schema(model):
    graph = model.graph
    assert isinstance(graph, nx.MultiDiGraph)
    assert graph.nodes["c1"]["kind"] == "initial"
    assert graph.nodes["c2"]["kind"] == "keyframe"
    assert graph.nodes["c2"]["frame"] == "object"
    assert set(graph.nodes["c2"]["pose"]) == {"position", "orientation", "position_std",
                                              "angular_std_deg"}
    assert graph.edges["c2", "c3", "equal:c2-c3:color"]["attribute"] == "color"
    assert graph.edges["c2", "c3", "equal:c2-c3:color"]["evidence"]["values"] == [
        "red", "blue", "green"]
    assert [c.id for c in model.constraints()] == [
        "unary:c2:category", "unary:c2:instance", "unary:c2:shape", "unary:c2:size",
        "unary:c3:category", "unary:c3:instance", "unary:c3:shape", "unary:c3:size",
        "equal:c2-c3:category", "equal:c2-c3:color",
        "equal:c2-c3:instance", "distinct:c2-c3"]  # category and instance: implied, kept
    assert model.object_groups == ["c2", "c3"]


def test_one_check_per_kind():
    assert set(NODE_CHECKS) == {"initial", "keyframe", "situational"}
    assert set(edge_kinds()) == {"relation", "equal", "linear", "order", "same_object",
                                 "distinct_object"}
    assert set(domain_kinds()) == {"discrete", "continuous"}


# -------------------------------------------------------------- every validation rule

S, O, F, B = "serving", "sorting", "figure2", "base"  # noqa: E741 (short task names in the table)
C2, C4 = (lambda d: node(d, "c2")), (lambda d: node(d, "c4"))
SIZE2 = lambda d: node(d, "c2")["unary"]["size"]  # serving: continuous
CAT2 = lambda d: node(d, "c2")["unary"]["category"]  # serving: discrete
POSE2 = lambda d: node(d, "c2")["pose"]
CONFIG = lambda d: d["graph"]["config"]
LINEAR = lambda d: edge(d, "linear:c5-c6:size")  # serving
EQUAL = lambda d: edge(d, "equal:c5-c6:color")  # serving
DISTINCT = lambda d: edge(d, "distinct:c2-c4")  # serving
RELATION = lambda d: edge(d, "relation:c2-on-c4")  # serving

RULES = [
    # the document
    (S, lambda d: drop(d, "format"), ["no 'format' field"]),
    (S, lambda d: put(d, "format", "kfsem.model/9"),
     ["'format' is 'kfsem.model/9', expected 'kfsem.model/1'"]),
    (S, lambda d: put(d, "format", ["kfsem.model/1"]), ["'format' is ['kfsem.model/1']"]),
    (S, lambda d: put(d, "format", "kfsem.scene/1"),
     ["this is a scene file, not a task model; the model comes first: kfsem solve MODEL SCENE"]),
    (S, lambda d: put(d, "format", "kfsem.demonstrations/1"),
     ["this is a demonstrations file, not a task model", "kfsem learn"]),
    (S, lambda d: put(d, "directed", False), ["'directed' is false, expected true"]),
    (S, lambda d: put(d, "multigraph", False), ["'multigraph' is false, expected true"]),
    (S, lambda d: put(d, "multigraph", 1), ["'multigraph' is 1, expected true"]),
    (S, lambda d: drop(d, "nodes"), ["'nodes' is missing"]),
    (S, lambda d: put(d, "edges", {}), ["'edges' is {}, expected a JSON array"]),
    (S, lambda d: put(d, "graph", []), ["'graph' is [], expected a JSON object"]),
    (S, lambda d: put(d, "links", []), ["unknown key(s) 'links'"]),
    # JSON hygiene, anywhere (evidence included): what loads must save back
    (S, lambda d: put(C2(d)["evidence"]["values"]["size"], 0, float("nan")),
     ["group 'c2'", "'evidence.values.size[0]' is nan, expected a finite number"]),
    (S, lambda d: put(SIZE2(d), "high", float("inf")), ["group 'c2'", "'unary.size.high' is inf"]),
    (S, lambda d: put(LINEAR(d), "slope", -float("inf")),
     ["constraint 'linear:c5-c6:size'", "'slope' is -inf"]),
    (S, lambda d: put(C2(d)["evidence"], "note", "a\udc80b"),
     ["'evidence.note'", "lone surrogate"]),
    (S, lambda d: put(C2(d)["evidence"], "\ud800", 1), ["has the key '\\ud800'", "lone surrogate"]),
    (S, lambda d: put(d["graph"], "frame", "w\ud800"), ["the graph attributes", "lone surrogate"]),
    (S, lambda d: put(C2(d)["evidence"], "deep", nested(40)),
     ["group 'c2'", "nests arrays or objects more than 32 deep"]),
    (S, lambda d: put(C2(d)["evidence"], "deep", nested(100_000)), ["more than 32 deep"]),
    (S, lambda d: put(C2(d)["evidence"], "pair", (1, 2)), ["'evidence.pair' is a tuple"]),
    (S, lambda d: put(C2(d)["evidence"], 7, "x"), ["has the key 7, expected a string"]),
    (S, lambda d: put(C2(d)["evidence"], "big", 10 ** 5000), ["whole number too long"]),
    (S, lambda d: put(C2(d)["evidence"], "n", np.float64(1.0)), ["float64, which is not"]),
    # graph attributes
    (S, lambda d: put(d["graph"], "format_version", 2), ["'format_version' is 2, expected 1"]),
    (S, lambda d: put(d["graph"], "format_version", True), ["'format_version' is true"]),
    (S, lambda d: put(d["graph"], "frame", ""), ["'frame' is '', expected a non-empty string"]),
    (S, lambda d: put(d["graph"], "frame", 3), ["'frame' is 3"]),
    (S, lambda d: put(d["graph"]["attributes"], "size", "fuzzy"),
     ["the graph attributes, 'attributes'", "'size' is 'fuzzy', expected one of 'discrete'"]),
    (S, lambda d: put(d["graph"], "attributes", ["size"]), ["'attributes' is ['size']"]),
    (S, lambda d: drop(d["graph"], "config"), ["the graph attributes", "'config' is missing"]),
    (S, lambda d: put(d["graph"], "config", "defaults"), ["'config' is 'defaults'"]),
    (S, lambda d: put(CONFIG(d), "w_max", "x"), ["'config'", "'w_max' is 'x', expected a number"]),
    (S, lambda d: put(CONFIG(d), "w_max", True), ["'w_max' is true, expected a number"]),
    (S, lambda d: put(CONFIG(d), "next_to_distance", -0.1), ["'next_to_distance' is -0.1",
                                                             "at least 0"]),
    (S, lambda d: put(CONFIG(d), "on_top_tolerance", 10 ** 30), ["'on_top_tolerance'",
                                                                 "at most 2**53"]),
    (S, lambda d: put(CONFIG(d), "range_rule", "median"), ["LearningConfig rejects it",
                                                           "range_rule"]),
    (S, lambda d: put(CONFIG(d), "range_rule", 2), ["'range_rule' is 2, expected a string"]),
    (S, lambda d: put(CONFIG(d), "wmax", 0.1), ["LearningConfig rejects it", "'wmax'"]),
    (S, lambda d: put(CONFIG(d), "min_correlation_samples", 2), ["min_correlation_samples"]),
    (S, lambda d: put(CONFIG(d), "std_ddof", 2), ["LearningConfig rejects it", "std_ddof"]),
    (S, lambda d: drop(d["graph"]["demonstrations"][1], "kept"),
     ["demonstration #2", "'kept' is missing"]),
    (S, lambda d: put(d["graph"]["demonstrations"][0], "keyframes", 0), ["'keyframes' is 0"]),
    (S, lambda d: put(d["graph"]["demonstrations"], 0, "demo"), ["demonstration #1",
                                                                 "expected a JSON object"]),
    (S, lambda d: put(d["graph"], "colour", 1), ["the graph attributes", "unknown key(s)"]),
    # the node list
    (S, lambda d: d["nodes"].append(copy.deepcopy(C2(d))), ["'c2' appears twice in 'nodes'"]),
    (S, lambda d: put(C2(d), "order", 9), ["its order is 9, so its id must be 'c9'"]),
    (S, lambda d: put(C2(d), "order", True), ["'order' is true, expected a whole number"]),
    (S, lambda d: put(C2(d), "order", 2.0), ["'order' is 2.0, expected a whole number"]),
    (S, lambda d: put(C2(d), "id", 2), ["node #2 of 'nodes'", "'id' is 2"]),
    (S, lambda d: drop(C2(d), "id"), ["node #2 of 'nodes'", "'id' is missing"]),
    (S, lambda d: d["nodes"].remove(node(d, "c3")), ["no group 'c3'"]),
    (S, lambda d: put(C2(d), "kind", "robot"), ["group 'c2'", "'kind' is 'robot', expected one"]),
    (S, lambda d: put(node(d, "c1"), "kind", "keyframe"),
     ["'c1', and no other, must be the initial group"]),
    (S, lambda d: d["nodes"].append("c7"), ["node #7 of 'nodes'", "expected a JSON object"]),
    # the initial group
    (S, lambda d: put(node(d, "c1"), "unary", {}), ["group 'c1'", "no 'unary' domains"]),
    (S, lambda d: drop(node(d, "c1"), "evidence"), ["group 'c1'", "'evidence' is missing"]),
    # keyframe groups
    (S, lambda d: drop(C2(d), "gripper"), ["group 'c2'", "'gripper' is missing"]),
    (S, lambda d: drop(C2(d), "action"), ["group 'c2'", "'action' is missing"]),
    (S, lambda d: put(C2(d), "gripper", "half"),
     ["group 'c2': 'gripper' is 'half', expected one of 'open', 'closed'"]),
    (S, lambda d: put(C2(d), "action", "push"), ["'action' is 'push'"]),
    (S, lambda d: put(C2(d), "frame", "world"), ["'frame' is 'world'"]),
    (S, lambda d: put(C2(d), "pose", None), ["'pose' is null, expected a JSON object"]),
    (S, lambda d: put(POSE2(d), "orientation", [1.0, 0.0]),
     ["group 'c2', 'pose'", "'orientation' is [1.0, 0.0], expected an array of 4 numbers"]),
    (S, lambda d: put(POSE2(d), "orientation", [0, 0, 0, 2]), ["has length 2, expected a unit"]),
    (S, lambda d: put(POSE2(d), "orientation", [0, 0, 0, 0]), ["has length 0, expected a unit"]),
    (S, lambda d: put(POSE2(d)["position"], 1, "0"), ["'position[1]' is '0', expected a number"]),
    (S, lambda d: put(POSE2(d)["position"], 1, 2 ** 60), ["'position[1]'", "at most 2**53"]),
    (S, lambda d: put(POSE2(d)["position_std"], 0, -1e-3), ["'position_std[0]'", "at least 0"]),
    (S, lambda d: put(POSE2(d), "angular_std_deg", 200), ["'angular_std_deg'", "at most 180"]),
    (S, lambda d: put(POSE2(d), "speed", 1), ["'pose'", "unknown key(s) 'speed'"]),
    (S, lambda d: put(C2(d)["effect"], "grasp", "on the table"),
     ["'effect'", "'grasp' is 'on the table', expected 'grasping'"]),
    (S, lambda d: put(C2(d), "effect", {"changed": ["size"]}), ["'effect'", "'grasp' is missing"]),
    (S, lambda d: put(C2(d), "unary", []), ["'unary' is [], expected a JSON object"]),
    (S, lambda d: put(C2(d), "colour", "red"), ["group 'c2'", "unknown key(s) 'colour'"]),
    (B, lambda d: put(node(d, "c3"), "unary", {"shape": {"kind": "discrete", "value": "cube",
                                                         "values": ["cube"]}}),
     ["group 'c3'", "a base-frame group selects no object"]),
    (B, lambda d: d["edges"].append({"kind": "distinct_object", "evidence": {}, "source": "c2",
                                     "target": "c3", "key": "distinct:c2-c3"}),
     ["constraint 'distinct:c2-c3'", "its target 'c3' selects no scene object"]),
    # unary domains
    (S, lambda d: put(C4(d)["unary"]["size"], "high", "0.2"),
     ["model file 'm.json': group 'c4', unary 'size': 'high' is '0.2', expected a number"]),
    (S, lambda d: put(SIZE2(d), "low", 0.2),
     ["unary 'size'", "'low' is 0.2 but 'high' is 0.164585090039", "low <= high"]),
    (S, lambda d: put(SIZE2(d), "high", True), ["'high' is true, expected a number"]),
    (S, lambda d: put(SIZE2(d), "high", 2 ** 60), ["'high'", "at most 2**53"]),
    (S, lambda d: put(SIZE2(d), "std", -0.01), ["'std' is -0.01", "at least 0"]),
    (S, lambda d: put(SIZE2(d), "values", []), ["'values' is [], expected a non-empty array"]),
    (S, lambda d: put(SIZE2(d)["values"], 0, "0.06"), ["'values[0]' is '0.06'"]),
    (S, lambda d: drop(SIZE2(d), "mean"), ["unary 'size'", "'mean' is missing"]),
    (S, lambda d: put(SIZE2(d), "kind", "discrete"),
     ["unary 'size'", "'kind' is 'discrete', expected 'continuous'"]),
    (S, lambda d: drop(SIZE2(d), "kind"), ["unary 'size'", "'kind' is missing"]),
    (S, lambda d: put(C2(d)["unary"], "weight", copy.deepcopy(SIZE2(d))),
     ["unary 'weight'", "not declared"]),
    (S, lambda d: put(C2(d)["unary"], "size", 0.05), ["unary 'size'", "expected a JSON object"]),
    (S, lambda d: put(CAT2(d), "value", 1.5),
     ["unary 'category'", "'value' is 1.5, expected a string or a whole number"]),
    (S, lambda d: put(CAT2(d), "value", True), ["'value' is true, expected a string"]),
    (S, lambda d: put(CAT2(d), "value", None), ["'value' is null"]),
    (S, lambda d: put(CAT2(d), "value", ["fruit"]), ["'value' is ['fruit']"]),
    (S, lambda d: put(CAT2(d)["values"], 2, 0.5), ["'values[2]' is 0.5"]),
    (S, lambda d: put(CAT2(d), "low", 0.5), ["unary 'category'", "unknown key(s) 'low'"]),
    # situational groups
    (S, lambda d: drop(C4(d), "anchor"), ["group 'c4'", "'anchor' is missing"]),
    (S, lambda d: put(C4(d), "anchor", "c99"),
     ["group 'c4'", "'anchor' is 'c99', expected the id of a group in 'nodes'"]),
    (S, lambda d: put(node(d, "c5"), "anchor", "c1"),
     ["group 'c5'", "its anchor 'c1' is neither a keyframe group with frame 'object' nor a "
      "situational group"]),
    (S, lambda d: put(C4(d), "relation", "under"), ["'relation' is 'under', expected one of"]),
    (S, lambda d: put(C4(d), "relation", "has"),
     ["group 'c4'", "needs exactly one relation constraint, 'relation:c2-has-c4'"]),
    (S, lambda d: d["edges"].remove(RELATION(d)), ["group 'c4'", "'edges' have none"]),
    # the edge list
    (S, lambda d: put(DISTINCT(d), "target", "c2"), ["joins group 'c2' to itself"]),
    (S, lambda d: put(DISTINCT(d), "source", "c1"), ["involves the initial group 'c1'"]),
    (S, lambda d: put(DISTINCT(d), "source", "c99"),
     ["constraint 'distinct:c2-c4'", "'source' is 'c99', expected the id of a group"]),
    (S, lambda d: put(DISTINCT(d), "target", ["c4"]), ["'target' is ['c4']"]),
    (S, lambda d: d["edges"].append(copy.deepcopy(DISTINCT(d))),
     ["constraint 'distinct:c2-c4'", "this key appears twice in 'edges'"]),
    (S, lambda d: put(DISTINCT(d), "kind", "magic"), ["'kind' is 'magic', expected one of"]),
    (S, lambda d: drop(DISTINCT(d), "key"), ["edge #2 of 'edges'", "'key' is missing"]),
    (S, lambda d: put(DISTINCT(d), "key", 5), ["edge #2 of 'edges'", "'key' is 5"]),
    (S, lambda d: put(DISTINCT(d), "key", "different:c2-c4"),
     ["constraint 'different:c2-c4'", "its key must be 'distinct:c2-c4'"]),
    (S, lambda d: DISTINCT(d).update(source="c4", target="c2", key="distinct:c4-c2"),
     ["it runs from 'c4' back to 'c2'"]),
    (S, lambda d: put(DISTINCT(d), "evidence", []), ["'evidence' is [], expected a JSON object"]),
    (S, lambda d: drop(DISTINCT(d), "evidence"), ["'evidence' is missing"]),
    (S, lambda d: put(DISTINCT(d), "attribute", "size"), ["unknown key(s) 'attribute'"]),
    (O, lambda d: d["edges"].append({**copy.deepcopy(edge(d, "same:c3-c5")),
                                     "kind": "distinct_object", "key": "distinct:c3-c5"}),
     ["groups 'c3' and 'c5' cannot also be"]),
    # relation edges
    (S, lambda d: put(RELATION(d), "relation", "under"), ["'relation' is 'under'"]),
    (S, lambda d: put(RELATION(d), "relation", "has"),
     ["constraint 'relation:c2-on-c4'",
      "group 'c4' has anchor 'c2' and relation 'on'",
      "but this constraint runs from 'c2' with relation 'has'"]),
    (S, lambda d: drop(RELATION(d), "relation"), ["'relation' is missing"]),
    # equal edges
    (S, lambda d: put(EQUAL(d), "attribute", "size"),
     ["'attribute' is 'size', expected a discrete attribute"]),
    (S, lambda d: put(EQUAL(d), "attribute", "weight"), ["'attribute' is 'weight'"]),
    (S, lambda d: put(EQUAL(d), "chain", ["c2", "c3"]),
     ["constraint 'equal:c5-c6:color'", "a chain holding 'c5' and 'c6' side by side"]),
    (S, lambda d: put(EQUAL(d), "chain", ["c99", "c6"]), ["'chain[0]' is 'c99'"]),
    (S, lambda d: put(EQUAL(d), "chain", ["c1", "c5", "c6"]), ["'chain[0]' is 'c1'"]),
    (S, lambda d: put(EQUAL(d), "chain", ["c6", "c5"]), ["groups in order, each once"]),
    (S, lambda d: put(EQUAL(d), "chain", "c5-c6"), ["'chain' is 'c5-c6', expected a JSON array"]),
    (S, lambda d: put(EQUAL(d), "chain", ["c2", "c5", "c6"]),
     ["needs the constraint 'equal:c2-c5:color' with the same chain"]),
    (S, lambda d: drop(EQUAL(d), "chain"), ["'chain' is missing"]),
    # linear edges
    (S, lambda d: put(LINEAR(d), "attribute", "color"),
     ["'attribute' is 'color', expected a continuous attribute"]),
    (S, lambda d: put(LINEAR(d), "tolerance", -0.001), ["'tolerance' is -0.001", "at least 0"]),
    (S, lambda d: put(LINEAR(d), "slope", "1"), ["'slope' is '1', expected a number"]),
    (S, lambda d: put(LINEAR(d), "intercept", False), ["'intercept' is false"]),
    (S, lambda d: put(LINEAR(d), "correlation", 1.5), ["'correlation' is 1.5", "at most 1"]),
    (S, lambda d: put(LINEAR(d), "slope", 10 ** 400), ["'slope'", "at most 2**53"]),
    (S, lambda d: drop(LINEAR(d), "correlation"), ["'correlation' is missing"]),
    (F, lambda d: edge(d, "linear:c2-c3:size").update(source="c3", target="c2",
                                                      key="linear:c3-c2:size"),
     ["it runs from 'c3' back to 'c2'"]),
]


def _id(rule) -> str:
    return rule[2][-1][:60]


@pytest.mark.parametrize("task, mutate, expected", RULES, ids=[_id(r) for r in RULES])
def test_every_rule_names_the_place(task, mutate, expected):
    document = base_frame_document() if task == B else bundled(task)
    model_from_dict(copy.deepcopy(document))  # valid before the mutation
    mutate(document)
    with pytest.raises(ModelFileError) as error:
        model_from_dict(document, source="m.json")
    message = str(error.value)
    assert message.startswith("model file 'm.json': ")
    for words in expected:
        assert words in message, message
    message.encode("utf-8")  # printable, even when the problem is a lone surrogate


def test_settings_left_out_of_the_config_mean_their_defaults():
    document = bundled("serving")
    del document["graph"]["config"]["w_max"]
    assert model_from_dict(document).config.w_max == 0.02


def test_a_hand_built_graph_that_cannot_be_serialised(tmp_path):
    graph = nx.MultiDiGraph()
    graph.add_node("c1", kind="initial")  # no order
    with pytest.raises(ModelFileError, match="cannot be saved to .*cannot be serialised"):
        save_model(TaskModel(graph), tmp_path / "m.json")
    assert not list(tmp_path.iterdir())


def test_not_an_object():
    with pytest.raises(ModelFileError, match="it is \\[\\], not a JSON object"):
        model_from_dict([], source="m.json")


# ------------------------------------------------------------------------ reading files


def write_bytes(tmp_path, data: bytes) -> Path:
    path = tmp_path / "model.json"
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("data, expected", [
    (b"[", "not valid JSON (Expecting value at line 1, column 2)"),
    (b"[" * 100_000 + b"]" * 100_000, "nest too deeply"),
    (b"[" * 200 + b"]" * 200, "not a JSON object"),
    (b'{"format": 1' + b"0" * 5000 + b"}", "not valid JSON here (Exceeds the limit"),
    (b'{"format": "kfsem.model/1\xff"}', "not UTF-8 text (byte 25"),
    (b"\xef\xbb\xbf{}", "Unexpected UTF-8 BOM"),
    (b'{"format": "kfsem.model/1", "format": "kfsem.model/1"}', "the key 'format' twice"),
    (b'{"format": "kfsem.scene/1", "objects": []}', "this is a scene file"),
    (b'{"format": "\\ud800"}', "'format' is '\\ud800'"),
])
def test_unreadable_files(tmp_path, data, expected):
    path = write_bytes(tmp_path, data)
    with pytest.raises(ModelFileError) as error:
        load_model(path)
    assert expected in str(error.value) and str(path) in str(error.value)


def test_json_literals_nan_and_surrogates_name_their_place(tmp_path):
    text = (ROOT / "models" / "serving.json").read_text(encoding="utf-8")
    low = f'"low": {bundled("serving")["nodes"][1]["unary"]["size"]["low"]!r}'  # c2's
    with pytest.raises(ModelFileError, match="group 'c2': 'unary.size.low' is nan"):
        load_model(write_bytes(tmp_path, text.replace(low, '"low": NaN', 1).encode()))
    with pytest.raises(ModelFileError, match="group 'c2': 'unary.size.low' is inf"):
        load_model(write_bytes(tmp_path, text.replace(low, '"low": 1e999', 1).encode()))
    with pytest.raises(ModelFileError, match="the graph attributes: 'frame'.*lone surrogate"):
        load_model(write_bytes(tmp_path, text.replace('"world"', '"\\udfff"', 1).encode()))


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(ModelFileError, match="cannot read model file .*No such file"):
        load_model(tmp_path / "missing.json")
    with pytest.raises(ModelFileError, match="cannot read model file"):
        load_model(tmp_path)


# ---------------------------------------------------------------------- atomic saving


@pytest.fixture
def saved(model, tmp_path):
    """An existing model file and its bytes."""
    path = tmp_path / "model.json"
    save_model(model, path)
    return path, path.read_bytes()


def untouched(path: Path, before: bytes) -> None:
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]  # no temporary left


def edited(model: TaskModel, change) -> TaskModel:
    """A new model from a changed copy of ``model``'s graph (models themselves are immutable)."""
    graph = model.graph
    change(graph)
    return TaskModel(graph)


def test_nan_is_refused_before_any_file_is_touched(model, saved):
    path, before = saved
    model = edited(model, lambda g: g.nodes["c2"]["unary"]["size"].update(high=float("nan")))
    with pytest.raises(ModelFileError, match="cannot be saved to .*group 'c2': "
                                             "'unary.size.high' is nan.*Nothing was written"):
        save_model(model, path)
    untouched(path, before)


def test_a_lone_surrogate_is_refused_before_any_file_is_touched(model, saved):
    path, before = saved
    renamed = edited(model, lambda g: g.nodes["c2"]["evidence"]["demonstrations"]
                     .__setitem__(0, "demo \udc80"))
    with pytest.raises(ModelFileError, match="lone surrogate"):
        save_model(renamed, path)
    declared = edited(model, lambda g: g.graph["attributes"].update({"\ud800": "discrete"}))
    with pytest.raises(ModelFileError, match="lone surrogate"):
        save_model(declared, path)
    untouched(path, before)


def test_an_invalid_model_is_refused(model, saved):
    path, before = saved
    half = edited(model, lambda g: g.nodes["c2"].update(gripper="half"))
    with pytest.raises(ModelFileError, match="group 'c2': 'gripper' is 'half'"):
        save_model(half, path)
    untouched(path, before)
    with pytest.raises(ModelFileError, match="save_model takes a TaskModel, got dict"):
        save_model(model.to_dict(), path)
    untouched(path, before)


@pytest.mark.parametrize("step", ["write", "replace"])
def test_a_failing_write_is_a_model_file_error_and_leaves_the_old_file(model, saved, monkeypatch,
                                                                       step):
    """save_model writes through kfsem_csp.io.outputs (tested in tests/test_outputs.py)."""
    path, before = saved

    def fail(*args):
        raise OSError(28, "No space left on device")

    changed = edited(model, lambda g: g.nodes["c2"]["evidence"]["demonstrations"]
                     .__setitem__(0, "renamed"))
    monkeypatch.setattr(os, step, fail)
    with pytest.raises(ModelFileError, match="cannot write .*No space left on device"):
        save_model(changed, path)
    monkeypatch.undo()
    untouched(path, before)
    save_model(changed, path)  # the same save succeeds once the disk has room
    assert load_model(path) == changed
