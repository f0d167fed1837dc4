"""A model is read without networkx, and is the model networkx would have built (issue 26).

networkx's package imports all of its algorithms (0.2 CPU seconds in a fresh process), and
reproduction needs none of them: ``model_from_dict`` takes the nodes and edges of a document
in networkx's order itself, checked here against networkx.
"""

import json
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from kfsem_csp import ModelFileError, TaskModel, load_model, model_from_dict

ROOT = Path(__file__).resolve().parent.parent


# ---- the model read without networkx --------------------------------------------------------

def _networkx_document(document: dict) -> dict:
    """What loading ``document`` gave when it built the graph with networkx: nodes added in
    group order, edges in file order, written back by ``nx.node_link_data``."""
    graph = nx.MultiDiGraph(**document["graph"])
    for node in sorted(document["nodes"], key=lambda n: n["order"]):
        graph.add_node(node["id"], **{k: v for k, v in node.items() if k != "id"})
    for edge in document["edges"]:
        graph.add_edge(edge["source"], edge["target"], key=edge["key"],
                       **{k: v for k, v in edge.items() if k not in ("source", "target", "key")})
    return {"format": document["format"], **nx.node_link_data(graph, edges="edges")}


@pytest.mark.parametrize("task", ["figure2", "serving", "sorting", "stacking"])
def test_a_model_read_without_networkx_is_the_one_networkx_built(task):
    """Nodes and edges in any file order (shuffled here) come out in networkx's order."""
    document = json.loads((ROOT / "models" / f"{task}.json").read_text(encoding="utf-8"))
    rng = np.random.default_rng(26)
    for _ in range(5):
        document["nodes"] = [document["nodes"][i] for i in rng.permutation(len(document["nodes"]))]
        document["edges"] = [document["edges"][i] for i in rng.permutation(len(document["edges"]))]
        expected = _networkx_document(document)
        model = model_from_dict(document)
        assert model.to_dict() == expected
        assert [e["key"] for e in model.to_dict()["edges"]] == [e["key"] for e in expected["edges"]]
        graph = model.graph
        assert list(graph.edges(keys=True, data=True)) == [
            (e["source"], e["target"], e["key"],
             {k: v for k, v in e.items() if k not in ("source", "target", "key")})
            for e in expected["edges"]]
        assert TaskModel(graph) == model
        assert ([c.id for c in TaskModel(graph).constraints()]
                == [c.id for c in model.constraints()])


def test_the_document_a_model_gives_shares_nothing_with_it():
    """``to_dict`` gave the model's own graph attributes (``nx.node_link_data`` shares them)."""
    model = load_model(ROOT / "models" / "serving.json")
    before = json.dumps(model.to_dict())
    given = model.to_dict()
    given["graph"]["attributes"]["weight"] = "continuous"
    given["nodes"][1]["unary"].clear()
    given["edges"][0]["evidence"].clear()
    assert json.dumps(model.to_dict()) == before
    assert "weight" not in model.attributes


@pytest.mark.parametrize("graph", [nx.DiGraph(), nx.MultiGraph(), nx.Graph()],
                         ids=["DiGraph", "MultiGraph", "Graph"])
def test_a_graph_that_is_not_a_directed_multigraph_is_refused_by_name(graph):
    """A DiGraph failed later with a TypeError (no edge keys); an undirected MultiGraph was
    taken, its edges' directions left to networkx's iteration."""
    graph.add_edge("c2", "c3")
    with pytest.raises(ModelFileError, match=f"networkx MultiDiGraph .*not a "
                                             f"{type(graph).__name__}: build it as "
                                             "nx.MultiDiGraph"):
        TaskModel(graph)
