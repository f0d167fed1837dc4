"""Reading a model and reproducing load neither scipy.stats, networkx nor ortools (issue 26).

Importing kfsem_csp took 1.4-1.5 CPU seconds in a fresh process, most of it scipy.stats and
networkx (whose package imports all of its algorithms), which only learning uses. A fresh
interpreter is the only place where ``sys.modules`` shows what a use loads: one runs the
library's reproduction path on the bundled scenes, one runs ``kfsem solve`` as the command does
and tells at exit what it loaded, both started before the first test
(``start_early``, see conftest.Early). The CPU this costs is measured by
``benchmarks/bench_startup.py``, not asserted here.

The model read without networkx must be the one its graph gives: ``model_from_dict`` takes
the nodes and edges in networkx's order itself, checked here against networkx.
"""

import json
import sys
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from kfsem_csp import ModelFileError, TaskModel, load_model, model_from_dict

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "instances"
#: Loaded only by learning (scipy.stats, networkx) or by CP-SAT running (ortools).
HEAVY = ("scipy.stats", "networkx", "networkx.algorithms", "ortools")

PROGRAM = f"""
import sys
HEAVY = {HEAVY!r}

def loaded():
    return [name for name in HEAVY if name in sys.modules]

import kfsem_csp as kf
print("imported:", loaded())
model = kf.load_model({str(ROOT / "models" / "stacking.json")!r})
two, none = (kf.load_scene({str(SCENES / "stacking" / "scenes")!r} + "/" + name)
             for name in ("two_pairs.json", "case1.json"))
others = [(kf.load_model({str(ROOT / "models")!r} + f"/{{task}}.json"),
           kf.load_scene({str(SCENES)!r} + f"/{{task}}/scenes/scene1.json"))
          for task in ("sorting", "serving")]
print("read:", loaded())
found = [kf.solve(model, two).decided_by, kf.explain(model, none).status.value,
         *(kf.solve(m, s).decided_by for m, s in others)]
print("reproduced:", found, [name for name in loaded() if not name.startswith("networkx")])
print("networkx after reproducing:", [name for name in loaded() if name.startswith("networkx")])
"""

SOLVE = ["solve", str(ROOT / "models" / "stacking.json"),
         str(SCENES / "stacking" / "scenes" / "two_pairs.json")]
#: ``kfsem solve`` as the kfsem command runs it (the package's __main__), telling at exit
#: which of the heavy modules it loaded.
CLI = f"""
import atexit, runpy, sys
atexit.register(lambda: print("loaded:", [name for name in {HEAVY!r} if name in sys.modules],
                              file=sys.stderr))
sys.argv = ["kfsem", *{SOLVE!r}]
runpy.run_module("kfsem_csp.cli", run_name="__main__", alter_sys=True)
"""


def start_early(early):
    """The two programs, started before the first test (conftest.Early)."""
    early.run("startup library", [sys.executable, "-c", PROGRAM])
    early.run("startup kfsem solve", [sys.executable, "-c", CLI])


def _finished(early, name: str):
    """The run ``name``, ended well (started now unless it was before the first test)."""
    start_early(early)
    done = early[name].result()
    assert done.returncode == 0, done.stderr
    return done


@pytest.fixture
def lines(early):
    """What the library program printed, line by line."""
    return _finished(early, "startup library").stdout.splitlines()


@pytest.fixture
def solve_loaded(early):
    """The heavy modules ``kfsem solve`` had loaded when it exited."""
    done = _finished(early, "startup kfsem solve")
    assert done.stdout.startswith(f"{SOLVE[-1]}: a grouping\n"), done.stdout
    return done.stderr.splitlines()[-1]


def test_importing_and_reading_a_model_and_scenes_load_no_heavy_module(lines):
    assert lines[:2] == ["imported: []", "read: []"]


def test_reproducing_by_propagation_loads_neither_scipy_stats_nor_ortools(lines):
    assert lines[2] == ("reproduced: ['propagation', 'infeasible', 'propagation', "
                        "'propagation'] []")


def test_reproducing_loads_no_networkx(lines):
    assert lines[3] == "networkx after reproducing: []"


def test_kfsem_solve_loads_neither_scipy_stats_nor_ortools(solve_loaded):
    assert solve_loaded in ("loaded: []", "loaded: ['networkx', 'networkx.algorithms']")


def test_kfsem_solve_loads_no_networkx(solve_loaded):
    assert solve_loaded == "loaded: []"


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
