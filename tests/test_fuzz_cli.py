"""Hypothesis: mutated bundled files through the kfsem command line.

Whatever a file holds, ``kfsem`` ends with exit 0-3 and, for bad input, exit 2 with
a one-paragraph message naming the file; never exit 4 (an internal error), never a
traceback. The default profile is derandomised and small for CI (60 examples, 30 for
``learn``); set ``KFSEM_HYPOTHESIS_PROFILE=fuzz-long`` for a longer run (see docs/testing.md).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kfsem_csp.cli import main

ROOT = Path(__file__).resolve().parent.parent
settings.register_profile("cli-ci", max_examples=60, derandomize=True, deadline=None,
                          database=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("cli-fuzz-long", max_examples=2000, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow])
PROFILE = ("cli-fuzz-long" if os.environ.get("KFSEM_HYPOTHESIS_PROFILE") == "fuzz-long"
           else "cli-ci")

TASKS = ["stacking", "serving", "sorting", "figure2"]
ODD_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5),
    st.just("\ud800"), st.just([]), st.just({}), st.just([0.0, 0.0]),
    st.just({"x": 0, "y": 0, "z": 0, "w": 0}))


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    found = [prefix]
    if isinstance(value, dict):
        for key, item in value.items():
            found += _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for index, item in enumerate(value[:4]):
            found += _paths(item, (*prefix, index))
    return found


@st.composite
def mutated(draw, path: Path) -> str:
    """The file's JSON with one value replaced or removed, or its text cut or wrapped deep."""
    document = json.loads(path.read_text(encoding="utf-8"))
    how = draw(st.sampled_from(["replace", "remove", "truncate", "deep"]))
    if how == "truncate":
        text = json.dumps(document)
        return text[:draw(st.integers(0, len(text) - 1))]
    if how == "deep":
        return "[" * 100_000 + "]" * 100_000
    places = _paths(document)[1:]
    place = draw(st.sampled_from(places))
    parent = document
    for key in place[:-1]:
        parent = parent[key]
    if how == "remove" and isinstance(parent, dict):
        del parent[place[-1]]
    else:
        parent[place[-1]] = draw(ODD_VALUES)
    return json.dumps(document, allow_nan=True)


def _kfsem(*args: str) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, err.getvalue()


def _check(code: int, stderr: str, path: str) -> None:
    assert code in (0, 1, 2, 3), (code, stderr)
    assert "Traceback" not in stderr
    if code == 2:
        assert stderr.startswith("kfsem: ") and path in stderr, stderr


def _write(folder: str, name: str, text: str) -> str:
    target = Path(folder) / name
    target.write_text(text, encoding="utf-8", errors="surrogatepass")
    return str(target)


@settings(settings.get_profile(PROFILE))
@given(st.data())
def test_a_mutated_model_file_never_crashes_kfsem(data):
    task = data.draw(st.sampled_from(TASKS))
    text = data.draw(mutated(ROOT / "models" / f"{task}.json"))
    scenes = sorted((ROOT / "instances" / task / "scenes").glob("*.json"))
    scene = str(data.draw(st.sampled_from(scenes)))
    with tempfile.TemporaryDirectory() as folder:
        model = _write(folder, "model.json", text)
        for command in (["solve", model, scene], ["explain", model, scene, "--json"],
                        ["solve", model, scene, "--all", "--limit", "3"]):
            _check(*_kfsem(*command), model)


@settings(settings.get_profile(PROFILE))
@given(st.data())
def test_a_mutated_scene_file_never_crashes_kfsem(data):
    task = data.draw(st.sampled_from(TASKS))
    scenes = sorted((ROOT / "instances" / task / "scenes").glob("*.json"))
    text = data.draw(mutated(data.draw(st.sampled_from(scenes))))
    with tempfile.TemporaryDirectory() as folder:
        scene = _write(folder, "scene.json", text)
        model = str(ROOT / "models" / f"{task}.json")
        for command in (["solve", model, scene, "--json"], ["explain", model, scene]):
            _check(*_kfsem(*command), scene)


@settings(settings.get_profile(PROFILE), max_examples=30 if PROFILE == "cli-ci" else 500)
@given(st.data())
def test_a_mutated_demonstrations_file_never_crashes_kfsem_learn(data):
    task = data.draw(st.sampled_from(TASKS))
    text = data.draw(mutated(ROOT / "instances" / task / "demonstrations.json"))
    with tempfile.TemporaryDirectory() as folder:
        demos = _write(folder, "demonstrations.json", text)
        _check(*_kfsem("learn", demos, "-o", str(Path(folder) / "model.json")), demos)
