"""Learning runs without the solver: ortools is loaded only when something is solved."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

LEARN_ONLY = f"""
import sys
import kfsem_csp
from kfsem_csp import learn, load_demonstrations, load_model, save_model
model = learn(load_demonstrations({str(ROOT / "instances/stacking/demonstrations.json")!r}))
save_model(model, sys.argv[1])
assert load_model(sys.argv[1]) == model
print(sorted(name for name in sys.modules if name.split(".")[0] == "ortools"))
"""


def _run(code: str, *args: str) -> str:
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_learning_and_the_model_file_leave_ortools_unloaded(tmp_path):
    assert _run(LEARN_ONLY, str(tmp_path / "model.json")) == "[]"


def test_solving_loads_ortools_when_it_is_called():
    code = ("import sys, kfsem_csp\n"
            "before = 'ortools' in sys.modules\n"
            "kfsem_csp.solve\n"
            "print(before, 'ortools' in sys.modules)")
    assert _run(code) == "False True"
