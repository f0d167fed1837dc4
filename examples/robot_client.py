#!/usr/bin/env python3
"""A robot-side client of ``kfsem serve``: send the scene the robot sees, execute the targets.

Uses only the Python standard library (``urllib.request``, ``json``), so it runs on the
robot's computer without kfsem-csp installed. Copy it and replace ``PrintingRobot`` with
a class that drives your arm (see ``Robot`` below); docs/robot-client.md explains the
request and every field of the response.

    python examples/robot_client.py --server http://127.0.0.1:8000 --model stacking scene.json
    perception | python examples/robot_client.py --model stacking        # the scene on stdin

Options: ``--token T`` (or the environment variable ``KFSEM_TOKEN``) when the server was
started with ``--token``; ``--version N`` for one version of the model (default: the
newest); ``--time-limit S`` seconds for the solve; ``--approach METRES`` to have the server
add a pre-grasp / pre-place pose to every target, which the robot then passes through on
its way in and out.

Exit status (for the program that calls this one):

    0  the task was executed (every target reached)
    1  the scene has no way of doing the task: the server's explanation is printed
    2  the server's time limit came before an answer ("unknown"); try again or give more time
    3  the server refused the request (an HTTP error): its error message is printed
    4  the request could not be made: usage, the scene file, no server at --server
    5  the robot raised an error while executing (the task was left unfinished)
"""

from __future__ import annotations

import abc
import argparse
import json
import os
import sys
import urllib.error
import urllib.parse
import urllib.request
from typing import Any, NoReturn

# Exit statuses, as listed above.
DONE, INFEASIBLE, UNKNOWN, REFUSED, NOT_ASKED, ROBOT_FAILED = 0, 1, 2, 3, 4, 5

Position = tuple[float, float, float]  # metres: x, y, z
Orientation = tuple[float, float, float, float]  # a unit quaternion: x, y, z, w


# ----------------------------------------------------------------------------- the robot


class Robot(abc.ABC):
    """What this client needs of a robot. Implement these two methods for your arm.

    ``move_to`` must bring the **tool frame** (``tool_frame`` of each target, e.g.
    ``tool0``: the frame the demonstrations recorded as the end effector) to the pose,
    given in ``frame`` (the model's base frame, e.g. ``world``), and return when it is
    there; raise an exception when it cannot (unreachable, collision), which stops the
    task. ``set_gripper`` gets ``"open"`` or ``"closed"``: the state the gripper must be in
    at the target it was just moved to (closed after a grasp, open after a release).
    """

    @abc.abstractmethod
    def move_to(self, position: Position, orientation: Orientation, frame: str) -> None:
        """Move the tool frame to ``position`` / ``orientation`` in ``frame``; block until there."""

    @abc.abstractmethod
    def set_gripper(self, state: str) -> None:
        """Open or close the gripper (``"open"`` or ``"closed"``); block until done."""


class PrintingRobot(Robot):
    """A robot that only prints each motion, one line each (a dry run)."""

    def move_to(self, position: Position, orientation: Orientation, frame: str) -> None:
        print(f"  move_to(position={position!r}, orientation={orientation!r}, frame={frame!r})",
              flush=True)

    def set_gripper(self, state: str) -> None:
        print(f"  set_gripper({state!r})", flush=True)


# ----------------------------------------------------------------------------- the server


class ServerRefused(Exception):
    """The server answered with an HTTP error; ``message`` is its own explanation."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(f"HTTP {status}: {message}")
        self.status, self.message = status, message


def solve(server: str, model: str, scene: bytes, *, token: str | None = None,
          version: int | None = None, time_limit: float | None = None,
          approach: float | None = None, timeout: float = 120.0) -> dict[str, Any]:
    """POST the scene (the bytes of a ``kfsem.scene/1`` JSON document) to
    ``/api/models/{model}/solve`` and return the server's answer, a dict with ``name``,
    ``version``, ``solution``, ``ros`` and ``text``.

    Raises :class:`ServerRefused` on an HTTP error (bad scene, unknown model, wrong token),
    ``urllib.error.URLError`` / ``OSError`` when the server cannot be reached.
    """
    query = {key: value for key, value in
             (("version", version), ("time_limit", time_limit), ("approach", approach))
             if value is not None}
    url = (f"{server.rstrip('/')}/api/models/{urllib.parse.quote(model, safe='')}/solve"
           + (f"?{urllib.parse.urlencode(query)}" if query else ""))
    headers = {"Content-Type": "application/json", "Accept": "application/json"}
    if token:
        headers["Authorization"] = f"Bearer {token}"
    request = urllib.request.Request(url, data=scene, headers=headers, method="POST")
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            return json.load(response)
    except urllib.error.HTTPError as error:
        # Every refusal of the service is {"error": {"type", "message", "place"}}; a proxy in
        # between may answer with something else, shown as it is.
        body = error.read().decode("utf-8", errors="replace")
        try:
            problem = json.loads(body)["error"]
            message = f"{problem['type']}: {problem['message']}"
            if problem.get("place"):
                message += f" (at {json.dumps(problem['place'])})"
        except (ValueError, KeyError, TypeError):
            message = body.strip() or error.reason
        raise ServerRefused(error.code, message) from None


# ----------------------------------------------------------------------------- executing


def execute(robot: Robot, targets: list[dict[str, Any]]) -> None:
    """Drive the robot through the targets, in the order the server gives them (the order
    of the demonstrated keyframes): for each, pass its approach pose (when asked for), move
    to the target, set the gripper, and back out through the approach pose."""
    for number, target in enumerate(targets, start=1):
        pose = target["pose"]
        relative = f", relative to object {target['reference']}" if target["reference"] else ""
        print(f"target {number}/{len(targets)}: group {target['group']}{relative}, "
              f"tool frame {target['tool_frame'] or '(not recorded)'}", flush=True)
        approach = target.get("approach")
        if approach:
            robot.move_to(*_pose(approach["pose"]), target["frame"])
        robot.move_to(*_pose(pose), target["frame"])
        robot.set_gripper(target["gripper"])
        if approach:
            robot.move_to(*_pose(approach["pose"]), target["frame"])


def _pose(pose: dict[str, Any]) -> tuple[Position, Orientation]:
    """A pose of the service (``{"position": {x, y, z}, "orientation": {x, y, z, w}}``) as
    two tuples."""
    p, q = pose["position"], pose["orientation"]
    return (p["x"], p["y"], p["z"]), (q["x"], q["y"], q["z"], q["w"])


# ----------------------------------------------------------------------------- the command


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # usage errors exit 4, not argparse's 2 (= unknown)
        self.print_usage(sys.stderr)
        self.exit(NOT_ASKED, f"{self.prog}: error: {message}\n")


def main(argv: list[str] | None = None, robot: Robot | None = None) -> int:
    parser = _Parser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", default="-",
                        help="a kfsem.scene/1 JSON file; '-' or nothing: read it from stdin")
    parser.add_argument("--server", default=os.environ.get("KFSEM_SERVER", "http://127.0.0.1:8000"),
                        help="the service's URL (default $KFSEM_SERVER or http://127.0.0.1:8000)")
    parser.add_argument("--model", required=True, help="the model's name in the server's store")
    parser.add_argument("--token", default=os.environ.get("KFSEM_TOKEN"),
                        help="the server's --token (default $KFSEM_TOKEN)")
    parser.add_argument("--version", type=int, help="the model's version (default: the newest)")
    parser.add_argument("--time-limit", type=float, help="seconds for the solve (default: the server's)")
    parser.add_argument("--approach", type=float, metavar="METRES",
                        help="ask for approach poses METRES back along the tool's -z")
    args = parser.parse_args(argv)
    robot = robot or PrintingRobot()

    # 1. The scene: in a real robot, what its perception sees, as kfsem.scene/1 JSON.
    try:
        if args.scene == "-":
            scene = sys.stdin.buffer.read()
        else:
            with open(args.scene, "rb") as file:
                scene = file.read()
    except OSError as error:
        print(f"robot_client: cannot read the scene: {error}", file=sys.stderr)
        return NOT_ASKED

    # 2. Ask the server. The scene is sent as it is; the server checks it and says what is wrong.
    try:
        answer = solve(args.server, args.model, scene, token=args.token, version=args.version,
                       time_limit=args.time_limit, approach=args.approach)
    except ServerRefused as refused:
        print(f"robot_client: the server refused the request: {refused}", file=sys.stderr)
        return REFUSED
    except (urllib.error.URLError, OSError, ValueError) as error:
        print(f"robot_client: no answer from {args.server}: {error}", file=sys.stderr)
        return NOT_ASKED

    # 3. Act on the answer.
    solution = answer["solution"]
    print(f"model {answer['name']} version {answer['version']}: {solution['status']}", flush=True)
    if solution["status"] == "infeasible":
        # The explanation, as lines for the operator: why no objects fit the task.
        for line in answer.get("text") or solution["explanation"]["reasons"]:
            print(line)
        return INFEASIBLE
    if solution["status"] != "feasible":
        # "unknown": the time limit came before an answer. Nothing was decided, so nothing
        # is done; the server's text says how far it got.
        for line in answer.get("text") or []:
            print(line)
        print("the time limit came before an answer; nothing was done (try again, or give "
              "--time-limit more seconds)")
        return UNKNOWN
    for group, object_id in solution["assignment"].items():
        print(f"  {group} -> object {object_id}")
    try:
        execute(robot, solution["targets"])
    except Exception as error:  # the robot could not go on: stop, and say where
        print(f"robot_client: the robot stopped: {type(error).__name__}: {error}", file=sys.stderr)
        return ROBOT_FAILED
    print("done")
    return DONE


if __name__ == "__main__":
    sys.exit(main())
