"""examples/robot_client.py against a real ``kfsem serve``, and benchmarks/bench_service.py
at its smallest (``--quick``). Answers only, never times: speed figures belong in the
benchmark's output.

The example runs as a robot's computer would run it, a subprocess of its own, and its
printed motions are compared with the targets the server answers for the same scene.
"""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest
from service_helpers import running_server

ROOT = Path(__file__).resolve().parent.parent
CLIENT = ROOT / "examples" / "robot_client.py"
BENCH = ROOT / "benchmarks" / "bench_service.py"
SCENES = ROOT / "instances" / "stacking" / "scenes"
FEASIBLE, INFEASIBLE = SCENES / "case2.json", SCENES / "case1.json"
TOKEN = "robot-client-test-token"

MOVE = re.compile(r"^\s+move_to\(position=(\(.*?\)), orientation=(\(.*?\)), frame=('.*?')\)$")
GRIPPER = re.compile(r"^\s+set_gripper\(('.*?')\)$")


def environment(**more: str) -> dict[str, str]:
    """This environment without KFSEM_TOKEN (unless given), so that no token leaks in."""
    return {**{k: v for k, v in os.environ.items() if k != "KFSEM_TOKEN"}, **more}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A server that requires TOKEN, holding the bundled stacking model."""
    store = tmp_path_factory.mktemp("store")
    with running_server(store, "--token", TOKEN, "--workers", "1") as url:
        status, answer = call(url, "/api/models/stacking", (ROOT / "models" / "stacking.json").read_bytes())
        assert status == 201, answer
        yield url


def call(url: str, path: str, body: bytes, token: str = TOKEN) -> tuple[int, dict]:
    """POST straight to the server: (status, document)."""
    request = urllib.request.Request(url + path, data=body, method="POST",
                                     headers={"Content-Type": "application/json",
                                              "Authorization": f"Bearer {token}"})
    try:
        with urllib.request.urlopen(request, timeout=60) as response:
            return response.status, json.load(response)
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


def run_client(url: str, *args: str, stdin: bytes | None = None,
               env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(CLIENT), "--server", url, "--model", "stacking", *args],
                          input=stdin, capture_output=True, timeout=60, env=env or environment())


def motions(stdout: str) -> list[tuple]:
    """The robot's calls as printed by PrintingRobot, in order."""
    found: list[tuple] = []
    for line in stdout.splitlines():
        if move := MOVE.match(line):
            found.append(("move_to", *(ast.literal_eval(part) for part in move.groups())))
        elif grip := GRIPPER.match(line):
            found.append(("set_gripper", ast.literal_eval(grip.group(1))))
    return found


def expected_motions(targets: list[dict]) -> list[tuple]:
    """What the example must do with the server's targets: (approach,) target, gripper
    (, approach), for each target in order."""
    def move(pose: dict, frame: str) -> tuple:
        p, q = pose["position"], pose["orientation"]
        return ("move_to", (p["x"], p["y"], p["z"]), (q["x"], q["y"], q["z"], q["w"]), frame)

    found: list[tuple] = []
    for target in targets:
        approach = [move(target["approach"]["pose"], target["frame"])] if "approach" in target else []
        found += [*approach, move(target["pose"], target["frame"]),
                  ("set_gripper", target["gripper"]), *approach]
    return found


@pytest.mark.parametrize("how", ["--token", "KFSEM_TOKEN, stdin, --approach"])
def test_feasible_scene_is_executed_target_by_target(server, how):
    body = FEASIBLE.read_bytes()
    if how == "--token":
        query, done = "", run_client(server, "--token", TOKEN, str(FEASIBLE))
    else:
        query = "?approach=0.05"
        done = run_client(server, "--approach", "0.05", "-", stdin=body,
                          env=environment(KFSEM_TOKEN=TOKEN))
    status, answer = call(server, f"/api/models/stacking/solve{query}", body)
    assert status == 200 and answer["solution"]["status"] == "feasible", answer
    targets = answer["solution"]["targets"]
    stdout = done.stdout.decode()
    assert done.returncode == 0, (stdout, done.stderr)
    assert motions(stdout) == expected_motions(targets)
    assert len(motions(stdout)) == (4 if query else 2) * len(targets) >= 4
    assert [m[1] for m in motions(stdout) if m[0] == "set_gripper"] == ["closed", "open"]
    assert stdout.rstrip().endswith("done")


def test_infeasible_scene_prints_the_explanation_and_exits_1(server):
    status, answer = call(server, "/api/models/stacking/solve", INFEASIBLE.read_bytes())
    assert status == 200 and answer["solution"]["status"] == "infeasible", answer
    done = run_client(server, "--token", TOKEN, str(INFEASIBLE))
    stdout = done.stdout.decode()
    assert done.returncode == 1, (stdout, done.stderr)
    assert motions(stdout) == []
    assert answer["text"] and all(line in stdout.splitlines() for line in answer["text"])
    assert answer["solution"]["explanation"]["reasons"][0] in stdout


def test_unknown_exits_2_and_does_nothing(server):
    # A time limit no solve can meet: the answer is "unknown", never "infeasible".
    done = run_client(server, "--token", TOKEN, "--time-limit", "0.000001", str(FEASIBLE))
    stdout = done.stdout.decode()
    assert done.returncode == 2, (stdout, done.stderr)
    assert "unknown" in stdout and motions(stdout) == []


def test_wrong_token_shows_the_servers_message_and_exits_3(server):
    status, answer = call(server, "/api/models/stacking/solve", FEASIBLE.read_bytes(), token="wrong")
    assert status == 401, answer
    done = run_client(server, "--token", "wrong", str(FEASIBLE))
    assert done.returncode == 3, (done.stdout, done.stderr)
    stderr = done.stderr.decode()
    assert answer["error"]["message"] in stderr and "401" in stderr
    assert motions(done.stdout.decode()) == []


def test_bench_service_quick_prints_its_tables():
    done = subprocess.run([sys.executable, str(BENCH), "--quick"], capture_output=True, text=True,
                          timeout=180, env=environment())
    assert done.returncode == 0, (done.stdout, done.stderr[-3000:])
    out = done.stdout
    assert re.search(r"^machine: nproc \d+, CPU .+, Python \d", out, re.MULTILINE)
    for header in (r"scene\s+objects\s+via\s+clients\s+client\s+requests\s+req/s\s+p50 ms\s+p99 ms",
                   r"N slow\s+time_limit\s+requests\s+req/s\s+p50 ms\s+p99 ms",
                   r"scene\s+objects\s+parse_document\s+schema check\s+scene_from_dict\s+solve"):
        assert re.search(header, out), header
    for source in ("paper: stacking/case2", "heldout_scenes stacking/highest",
                   "project bench_reproduction stacking"):
        assert re.search(rf"^{re.escape(source)}\s+[\d,]+\s+http\s+1\s+threads\s", out, re.MULTILINE)
        assert re.search(rf"^{re.escape(source)}\s+[\d,]+\s+in-process\s", out, re.MULTILINE)
    assert "HTTP " not in out.split("machine:")[-1]  # every request answered, none refused
    # The server it started is gone (its process group was stopped in a finally).
    pid = int(re.search(r"^server: .*\(pid (\d+)", out, re.MULTILINE).group(1))
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
