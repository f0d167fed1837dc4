"""Stage 6: the task-model graph and its versioned file."""

import json

import networkx as nx
import pytest
from builders import stacking_document

from kfsem_csp import ModelFileError, learn, load_model, save_model
from kfsem_csp.loading import demonstrations_from_dict
from kfsem_csp.modelfile import model_from_dict


@pytest.fixture
def model():
    return learn(demonstrations_from_dict(stacking_document()))


def test_round_trip_is_lossless(model, tmp_path):
    path = tmp_path / "model.json"
    save_model(model, path)
    loaded = load_model(path)
    assert loaded == model
    assert nx.utils.graphs_equal(loaded.graph, model.graph)
    assert loaded.graph.nodes["c2"] == model.graph.nodes["c2"]
    save_model(loaded, tmp_path / "again.json")
    assert (tmp_path / "again.json").read_text() == path.read_text()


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
        "equal:c2-c3:color", "distinct:c2-c3"]
    assert model.object_groups == ["c2", "c3"]


@pytest.mark.parametrize("mutate, expected", [
    (lambda d: d.update(format="kfsem.model/9"), "format is 'kfsem.model/9'"),
    (lambda d: d.pop("format"), "no 'format' field"),
    (lambda d: d["graph"].pop("config"), "lacks 'config'"),
    (lambda d: d["graph"]["config"].update(w_max="x"), "learning config is invalid"),
    (lambda d: d["nodes"][1].update(kind="robot"), "group 'c2' has no valid kind"),
    (lambda d: d["nodes"][1]["unary"]["size"].pop("low"), "lacks ['high', 'low']"),
    (lambda d: d["edges"][0].update(kind="magic"), "unknown kind 'magic'"),
    (lambda d: d["edges"][0].pop("attribute"), "lacks ['attribute']"),
    (lambda d: d.pop("nodes"), "graph is malformed"),
])
def test_bad_model_files(model, mutate, expected):
    document = json.loads(json.dumps(model.to_dict()))
    mutate(document)
    with pytest.raises(ModelFileError) as error:
        model_from_dict(document, source="m.json")
    assert expected in str(error.value) and "m.json" in str(error.value)


def test_unreadable_model_file(tmp_path):
    with pytest.raises(ModelFileError, match="cannot read"):
        load_model(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("[")
    with pytest.raises(ModelFileError, match="not valid JSON"):
        load_model(tmp_path / "bad.json")
