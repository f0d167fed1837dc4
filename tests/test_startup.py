"""Reading a model and reproducing load neither scipy (any of it), networkx nor ortools
(issue 26).

Importing kfsem_csp took 1.4-1.5 CPU seconds in a fresh process, most of it scipy.stats and
networkx (whose package imports all of its algorithms), which only learning uses; then
``import scipy.spatial.transform`` alone cost about 0.5 s (it loads scipy.spatial, and with
it scipy.sparse, scipy.linalg and scipy.special), for the quaternions of every solve, which
``kfsem_csp.quaternions`` now computes in numpy. scipy is still loaded, inside the functions
that need it, by learning, by reading a scene that has a ``transform`` (a frame to turn it
into: ``scipy.spatial.transform``), by spatial relations over more than 4,096 object pairs
(the k-d tree, ``scipy.spatial``), by the planners (``repairs`` and ``plan_repetitions``:
``scipy.sparse``) and by the pictures; none of the bundled scenes needs
any of these to be solved or explained.

A fresh interpreter is the only place where ``sys.modules`` shows what a use loads: one runs
the library's reproduction path on the bundled scenes, two run ``kfsem solve`` as the command
does (a feasible stacking scene, and a serving scene with no grouping, whose explanation
takes its spatial relations' boxes) and tell at exit what they loaded, all started before the
first test (``start_early``, see conftest.Early). The CPU this costs is measured by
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
#: Loaded only by learning (scipy, networkx), by the uses of scipy named above, or by CP-SAT
#: running (ortools). Any scipy module loads the scipy package, so "scipy" stands for all.
HEAVY = ("scipy", "networkx", "networkx.algorithms", "ortools")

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

#: Run name -> the ``kfsem solve`` arguments: a scene with a grouping, and one with none
#: (serving: its spatial relations' boxes are built to explain it).
SOLVES = {"startup kfsem solve": ["solve", str(ROOT / "models" / "stacking.json"),
                                  str(SCENES / "stacking" / "scenes" / "two_pairs.json")],
          "startup kfsem solve, no grouping": [
              "solve", str(ROOT / "models" / "serving.json"),
              str(SCENES / "serving" / "scenes" / "banana_on_plate.json")]}


def _cli(arguments: list[str]) -> str:
    """``kfsem`` with ``arguments`` as the command runs it (the package's __main__), telling
    at exit which of the heavy modules it loaded."""
    return f"""
import atexit, runpy, sys
atexit.register(lambda: print("loaded:", [name for name in {HEAVY!r} if name in sys.modules],
                              file=sys.stderr))
sys.argv = ["kfsem", *{arguments!r}]
runpy.run_module("kfsem_csp.cli", run_name="__main__", alter_sys=True)
"""


def start_early(early):
    """The three programs, started before the first test (conftest.Early)."""
    early.run("startup library", [sys.executable, "-c", PROGRAM])
    for name, arguments in SOLVES.items():
        early.run(name, [sys.executable, "-c", _cli(arguments)])


def _finished(early, name: str, code: int = 0):
    """The run ``name``, ended with exit ``code`` (started now unless it was before the first
    test)."""
    start_early(early)
    done = early[name].result()
    assert done.returncode == code, done.stderr
    return done


@pytest.fixture
def lines(early):
    """What the library program printed, line by line."""
    return _finished(early, "startup library").stdout.splitlines()


@pytest.fixture(params=[(name, code) for name, code in zip(SOLVES, (0, 1))],
                ids=["grouping", "no grouping"])
def solve_loaded(early, request):
    """The heavy modules ``kfsem solve`` had loaded when it exited, on a scene with a
    grouping (exit 0) and on one with none (exit 1)."""
    name, code = request.param
    done = _finished(early, name, code)
    scene = SOLVES[name][-1]
    assert done.stdout.startswith(f"{scene}: a grouping\n" if code == 0
                                  else f"{scene}:\n  no grouping exists:\n"), done.stdout
    return done.stderr.splitlines()[-1]


def test_importing_and_reading_a_model_and_scenes_load_no_heavy_module(lines):
    assert lines[:2] == ["imported: []", "read: []"]


def test_reproducing_by_propagation_loads_neither_scipy_nor_ortools(lines):
    assert lines[2] == ("reproduced: ['propagation', 'infeasible', 'propagation', "
                        "'propagation'] []")


def test_reproducing_loads_no_networkx(lines):
    assert lines[3] == "networkx after reproducing: []"


def test_kfsem_solve_loads_no_heavy_module(solve_loaded):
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
