"""The package's imports: learning runs without the solver; ortools loads only when CP-SAT runs.

One real subprocess (a fresh interpreter is the only place where sys.modules shows what
an import loads) learns, saves and loads a model, imports the result records
(``kfsem_csp.results``, and one by its old top-level name), looks up ``kfsem_csp.solve``, solves an
infeasible and a feasible scene that propagation decides, lists every grouping of one,
explains the infeasible one, asks for the cores and corrections of the feasible one (none
needed), and only then asks for the cheapest grouping (CP-SAT); it
starts before the first test of the session (``start_early``, see conftest.Early).
"""

import sys
from pathlib import Path

import pytest

import kfsem_csp

ROOT = Path(__file__).resolve().parent.parent

PROGRAM = f"""
import sys
import kfsem_csp
from kfsem_csp import learn, load_demonstrations, load_model, save_model

def loaded():
    return sorted(name for name in sys.modules if name.split(".")[0] == "ortools")

model = learn(load_demonstrations({str(ROOT / "instances/stacking/demonstrations.json")!r}))
save_model(model, sys.argv[1])
assert load_model(sys.argv[1]) == model
from kfsem_csp.results import Explanation, Groupings, Solution
import warnings
with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    assert kfsem_csp.Solution is Solution  # the old name, for one release
print("after learning:", loaded())
solve = kfsem_csp.solve
print("after looking up solve:", loaded(), solve.__module__)
model = load_model({str(ROOT / "models/stacking.json")!r})
def scene(name):
    return kfsem_csp.load_scene({str(ROOT / "instances/stacking/scenes")!r} + "/" + name)
none, two = scene("case1.json"), scene("two_pairs.json")
answers = [solve(model, none, time_limit=60).status.value, solve(model, two).decided_by,
           kfsem_csp.enumerate_groupings(model, two).decided_by,
           kfsem_csp.explain(model, none).status.value,
           kfsem_csp.all_cores(model, two).status.value,
           kfsem_csp.corrections(model, two).needed]
print("after solving by propagation:", answers, loaded())
cheapest = solve(model, two, objective=kfsem_csp.Travel())
print("after the cheapest grouping:", cheapest.status.value, "ortools" in sys.modules)
"""


def start_early(early):
    """The program's run, started before the first test (conftest.Early)."""
    early.run("imports", [sys.executable, "-c", PROGRAM, early.folder / "imports-model.json"])


@pytest.fixture
def lines(early):
    """What the program printed, line by line."""
    start_early(early)  # nothing new when it was started before the first test
    done = early["imports"].result()
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()


def test_learning_and_the_model_file_leave_ortools_unloaded(lines):
    assert lines[0] == "after learning: []"


def test_looking_up_solve_leaves_ortools_unloaded(lines):
    assert lines[1] == "after looking up solve: [] kfsem_csp.reproduce.solving"


def test_a_solve_decided_by_propagation_leaves_ortools_unloaded(lines):
    """Importing ortools (and the pandas it loads) took 1-3.6 s in a fresh process, paid by
    a solve(time_limit=0.05) that never ran CP-SAT (issue 24, item 10)."""
    assert lines[2] == ("after solving by propagation: ['infeasible', 'propagation', "
                        "'propagation', 'infeasible', 'feasible', False] []")


def test_ortools_loads_when_cp_sat_runs(lines):
    assert lines[3] == "after the cheapest grouping: feasible True"


def test_the_public_names_are_explicit():
    for name in ["load_demonstrations", "learn", "LearningConfig", "TaskModel", "save_model",
                 "load_model", "KfsemError", "load_scene", "solve", "enumerate_groupings",
                 "explain", "demonstrations_from_dict", "scene_from_dict", "model_from_dict"]:
        assert name in kfsem_csp.__all__
    assert len(set(kfsem_csp.__all__)) == len(kfsem_csp.__all__)
    for name in kfsem_csp.__all__:
        assert getattr(kfsem_csp, name) is not None
    assert set(kfsem_csp.__all__) <= set(dir(kfsem_csp))


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="module 'kfsem_csp' has no attribute 'solver'"):
        kfsem_csp.solver  # noqa: B018


def test_every_package_ships_in_a_built_wheel():
    """pyproject.toml lists the packages by hand: a folder left out would be missing from a
    non-editable install (the editable one the tests run on would not notice)."""
    import re  # tomllib is Python 3.11+, and the project supports 3.10

    text = (ROOT / "pyproject.toml").read_text()
    listed = set(re.findall(r'"([\w.]+)"', re.search(r"^packages = \[(.*?)\]", text,
                                                     re.S | re.M).group(1)))
    source = ROOT / "src"
    found = {".".join(init.parent.relative_to(source).parts)
             for init in source.rglob("__init__.py")}
    assert found <= listed, f"not in pyproject.toml's packages: {sorted(found - listed)}"
