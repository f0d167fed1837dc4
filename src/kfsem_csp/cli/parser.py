"""The ``kfsem`` argument parser: every subcommand and option, and the option combinations
refused as usage errors (exit 2) before any file is read."""

from __future__ import annotations

import argparse
import sys
from typing import Any, NoReturn

from ..io.bag_layout import GRIPPER_MIN_DURATION, TF_MAX_GAP
from ..results import APPROACH_AXES
from .ask import _ask
from .bag_info import _bag_info
from .commands import _batch, _demo, _explain, _learn, _show, _solve, _validate
from .console import EXIT_BAD_INPUT
from .import_bag import _REST_SECONDS, _import_bag
from .options import _ORIGIN
from .serve import TOKEN_VARIABLE, _serve


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # usage errors exit 2 without a traceback
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"kfsem: error: {message}\n")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive whole number")
    return value


def _metres(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} is not a distance in metres (>= 0)")
    return value


_MAX_ROS_SECONDS = 2**31 - 1  # a ROS 2 builtin_interfaces/Time's sec is an int32


def _ros_time(text: str) -> int:
    """ROS time in nanoseconds: seconds since 1970 as written (exact to the nanosecond), or
    ``now``."""
    if text == "now":
        import time

        return time.time_ns()
    whole, dot, fraction = text.partition(".")
    if not (whole.isascii() and whole.isdigit()) or (dot and not (
            fraction.isascii() and fraction.isdigit() and len(fraction) <= 9)) \
            or int(whole) > _MAX_ROS_SECONDS:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a ROS time: give seconds since 1970 (0 to {_MAX_ROS_SECONDS}, "
            "at most 9 decimals, e.g. 1734000000.5) or now")
    return int(whole) * 1_000_000_000 + int(fraction.ljust(9, "0") if dot else 0)


def _plotly_js(text: str) -> str:
    from ..view3d import plotly_js_problem  # loads numpy and scipy: only when asked for

    problem = plotly_js_problem(text)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return text


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number of seconds")
    return value


# Every option combination a command would otherwise ignore is refused as a usage error
# (exit 2) before any file is read. Options are written as the user writes them:
# "--bag", or "--format ros" for one value of an option.
_ONE_BAG = "the bag holds the targets of one grouping"


_ONE_PRINT = "the messages printed are those of one grouping"


_SCENE_ONLY = "a scene is read from the object poses alone"


_ONE_APPROACH = "approach poses are given for the targets of one grouping"
_ONE_PLAUSIBILITY = ("it judges one grouping and lists the alternatives itself "
                     "(kfsem_csp.plausible_groupings lists them all)")


_CONFLICTS: dict[str, tuple[tuple[str, str, str], ...]] = {
    "solve": (
        ("--repeat", "--all", "--repeat plans repetitions, --all lists groupings"),
        ("--repeat", "--limit", "--repeat plans repetitions, --limit lists groupings"),
        ("--bag", "--all", _ONE_BAG),
        ("--bag", "--limit", _ONE_BAG),
        ("--bag", "--repeat", _ONE_BAG),
        ("--format ros", "--all", _ONE_PRINT),
        ("--format ros", "--limit", _ONE_PRINT),
        ("--format ros", "--repeat", _ONE_PRINT),
        ("--format ros", "--json", "each chooses what is printed"),
        ("--approach", "--all", _ONE_APPROACH),
        ("--approach", "--limit", _ONE_APPROACH),
        ("--approach", "--repeat", _ONE_APPROACH),
        ("--plausibility", "--all", _ONE_PLAUSIBILITY),
        ("--plausibility", "--limit", _ONE_PLAUSIBILITY),
        ("--plausibility", "--repeat", _ONE_PLAUSIBILITY),
        ("--plausibility", "--format ros", _ONE_PLAUSIBILITY),
    ),
    "import-bag": tuple((option, "--scene", _SCENE_ONLY) for option in (
        "--tool-frame", "--ee-topic", "--gripper-topic", "--gripper-threshold",
        "--gripper-closed-above", "--gripper-joint", "--gripper-min-duration", "--keyframes",
        "--keyframe-topic", "--rest-seconds", "--schema", "--bag-attributes")),
}


_NEEDS: dict[str, tuple[tuple[str, str, str], ...]] = {
    "solve": (
        ("--start", "--objective travel", "it is where the travel starts"),
        ("--base", "--objective base-distance", "it is where the distances are measured from"),
        ("--start-time", "--bag or --format ros", "it is the stamp of the first ROS message"),
        ("--approach-axis", "--approach", "it is the tool axis of the approach poses"),
    ),
    "show": (
        ("--3d", "--scene", "the 3-D view shows a scene"),
        ("--grouping", "--scene", "it picks a grouping of the scene"),
        ("--plotly-js", "--3d", "the 3-D view loads plotly's script"),
    ),
    "import-bag": (
        ("--time", "--scene", "it is the instant of the scene"),
        ("--keyframe-topic", "--keyframes topic", "it is read for --keyframes topic only"),
        ("--keyframes topic", "--keyframe-topic", "each of its messages is a keyframe"),
        ("--rest-seconds", "--keyframes rest", "it is read for --keyframes rest only"),
    ),
}


#: The option naming each command's output file or folder (never standard output).
_OUTPUT_OPTION = {"learn": "-o", "ask": "-o", "show": "-o", "import-bag": "-o", "batch": "-o",
                  "solve": "--bag"}


_DESTINATION = {"-o": "output", "--3d": "three_d"}


def _given(args: argparse.Namespace, option: str) -> bool:
    """Whether ``option`` ("--bag", or "--format ros" for one value) is on the command line."""
    flag, _, value = option.partition(" ")
    held = getattr(args, _DESTINATION.get(flag, flag.lstrip("-").replace("-", "_")))
    if value:
        return held == value or (isinstance(held, list) and value in held)
    return held is not None and held is not False and held != []


def _option_problem(args: argparse.Namespace) -> str | None:
    """Why this combination of options cannot be carried out as given; None when it can."""
    for option, other, why in _CONFLICTS.get(args.command, ()):
        if _given(args, option) and _given(args, other):
            return f"{option} cannot be combined with {other}: {why}; drop one of them"
    for option, needed, why in _NEEDS.get(args.command, ()):
        if _given(args, option) and not any(_given(args, one) for one in needed.split(" or ")):
            return f"{option} needs {needed}: {why}"
    output = _OUTPUT_OPTION.get(args.command)
    if output is not None and getattr(args, _DESTINATION.get(output, output[2:])) == "-":
        return (f"{output} -: outputs are written to files, not to standard output; give a "
                "file name (./- for a file called '-')")
    return None


def _add_rules(command: argparse.ArgumentParser) -> None:
    rules = command.add_argument_group("operator rules")
    rules.add_argument("--pin", action="append", default=[], metavar="GROUP=OBJECT",
                       help="the group must select this object (repeatable)")
    rules.add_argument("--exclude", action="append", default=[], metavar="OBJECT",
                       help="no group may select this object (repeatable)")
    rules.add_argument("--relax", action="append", default=[], metavar="ID",
                       help="drop this learned constraint, e.g. equal:c2-c3:color (repeatable)")
    space = rules.add_mutually_exclusive_group()
    space.add_argument("--workspace-box", metavar="X0,Y0,Z0,X1,Y1,Z1",
                       help="every target must lie in this box (model frame, metres; write "
                            "--workspace-box=-0.2,... when it starts with a minus)")
    space.add_argument("--workspace-sphere", metavar="X,Y,Z,R",
                       help="every target must lie in this sphere")


def _add_objective(command: argparse.ArgumentParser) -> None:
    cost = command.add_argument_group("choosing the cheapest grouping")
    cost.add_argument("--objective", action="append", metavar="NAME",
                      choices=("travel", "base-distance", "not-in-goal"),
                      help="minimise this (repeatable, summed): travel (end-effector path "
                           "from --start through every target), base-distance (of the "
                           "objects handled, from --base), not-in-goal (avoid objects "
                           "already where the task puts them); with --all, list cheapest "
                           "first")
    cost.add_argument("--start", metavar="X,Y,Z",
                      help=f"where the hand starts, for travel (default {_ORIGIN})")
    cost.add_argument("--base", metavar="X,Y,Z",
                      help=f"the robot base, for base-distance (default {_ORIGIN})")
    cost.add_argument("--weight", action="append", metavar="OBJECT=COST",
                      help="a cost (metres of travel) for selecting this object (repeatable)")


def _add_gripper_reading(command: argparse.ArgumentParser, default_joints: str) -> None:
    """How a JointState gripper is read, the same for import-bag and bag-info."""
    command.add_argument("--gripper-joint", action="append", default=[], metavar="NAME",
                         help="a JointState finger joint, by name (repeatable; several are "
                              f"summed; default: {default_joints})")
    command.add_argument("--gripper-closed-above", action="store_true",
                         help="a larger JointState position is more closed (default: "
                              "smaller is)")
    command.add_argument("--gripper-threshold", metavar="T|CLOSE,OPEN",
                         help="the JointState position at which the gripper closes and the "
                              "one at which it opens (T: both; default: inferred from the "
                              "signal's open and closed plateaus, and printed)")
    command.add_argument("--gripper-min-duration", type=float, metavar="SECONDS",
                         help="how long a new gripper state must last to count (default "
                              f"{GRIPPER_MIN_DURATION} s)")


def _add_import_bag(commands: Any) -> None:
    bag_cmd = commands.add_parser("import-bag",
                                  help="demonstrations (or a scene) from ROS bags")
    bag_cmd.add_argument("bag", help="a ROS 1 .bag, a ROS 2 bag (directory, .mcap, .db3), or "
                         "a folder of bags (one demonstration each, sorted by name)")
    bag_cmd.add_argument("-o", "--output", required=True, help="the JSON file to write")
    bag_cmd.add_argument("--force", action="store_true", help="replace an existing output")
    bag_cmd.add_argument("--base-frame", required=True, help="the fixed frame of every pose")
    ee = bag_cmd.add_mutually_exclusive_group()
    ee.add_argument("--tool-frame", help="the end effector's /tf frame")
    ee.add_argument("--ee-topic", help="a geometry_msgs/PoseStamped topic in the base frame")
    bag_cmd.add_argument("--gripper-topic", help="a sensor_msgs/JointState or std_msgs/Bool "
                         "topic")
    _add_gripper_reading(bag_cmd, "the JointState's only joint")
    bag_cmd.add_argument("--keyframes", choices=("gripper", "topic", "rest"),
                         help="where the keyframes are (default: gripper)")
    bag_cmd.add_argument("--keyframe-topic", help="with --keyframes topic: one keyframe per "
                         "message")
    bag_cmd.add_argument("--rest-seconds", type=float, help="with --keyframes rest: how "
                         f"long the end effector stays still (default {_REST_SECONDS})")
    objects = bag_cmd.add_mutually_exclusive_group()
    objects.add_argument("--object-frame", action="append", default=[], metavar="FRAME",
                         help="an object's /tf frame (repeatable; default: every sidecar id)")
    objects.add_argument("--object-topic", help="a geometry_msgs/PoseArray topic: pose i is "
                         "the i-th object of the sidecar")
    sidecars = bag_cmd.add_mutually_exclusive_group(required=True)
    sidecars.add_argument("--attributes", metavar="SIDECAR", help="YAML/JSON: object id -> "
                          "{attributes: {...}, extent: {x:, y:, z:}}, for every bag")
    sidecars.add_argument("--bag-attributes", metavar="SIDECARS", help="YAML/JSON: bag name "
                          "-> sidecar, one per bag")
    bag_cmd.add_argument("--schema", action="append", metavar="NAME=KIND|FILE",
                         help="an attribute and its kind (discrete/continuous), repeatable; or "
                              "a YAML/JSON file mapping them")
    bag_cmd.add_argument("--clock", choices=("header", "bag"), default="header")
    bag_cmd.add_argument("--scene", action="store_true", help="write a kfsem.scene/1 file of "
                         "one instant instead")
    bag_cmd.add_argument("--time", type=float, help="with --scene: seconds after the first "
                         "instant at which every object is known (default: the last such "
                         "instant)")
    bag_cmd.add_argument("--tf-max-gap", type=_positive_seconds, default=TF_MAX_GAP,
                         metavar="SECONDS", help="a /tf transform is not interpolated across "
                         f"a wider gap between its stamps (default {TF_MAX_GAP})")
    bag_cmd.add_argument("--strict", action="store_true", help="every sidecar object must be "
                         "in every bag (default: the objects a bag lacks are left out, with a "
                         "note)")
    bag_cmd.set_defaults(run=_import_bag)


def _add_bag_info(commands: Any) -> None:
    info = commands.add_parser("bag-info", help="what a ROS bag holds (topics, rates, /tf "
                               "frames, gripper levels and events) and the import-bag command "
                               "line it suggests")
    info.add_argument("bag", help="a ROS 1 .bag or a ROS 2 bag (directory, .mcap, .db3)")
    info.add_argument("--gripper-topic", help="the gripper's sensor_msgs/JointState or "
                      "std_msgs/Bool topic (default: every topic of those types)")
    _add_gripper_reading(info, "the only joint, or those named like fingers")
    info.add_argument("--clock", choices=("header", "bag"), default="header",
                      help="place /tf and gripper messages at their header stamps or when "
                           "they were recorded (default: %(default)s)")
    info.add_argument("--json", action="store_true", help="print it as JSON")
    info.set_defaults(run=_bag_info)


def _add_batch(commands: Any) -> None:
    batch_cmd = commands.add_parser("batch", help="solve every scene of a folder against "
                                    "every model, into a resumable JSONL file")
    batch_cmd.add_argument("models", nargs="+", metavar="MODEL",
                           help="task models written by `kfsem learn`")
    batch_cmd.add_argument("--scenes", required=True, metavar="DIR", help="the folder of "
                           "scene files (*.json, *.yaml, *.yml; not its subfolders)")
    batch_cmd.add_argument("-o", "--output", required=True, metavar="FILE.jsonl",
                           help="one JSON record per job, appended; jobs already in it with the "
                                "same model, scene and time limit are skipped, so a stopped "
                                "batch resumes")
    where = batch_cmd.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=_positive_int, metavar="N",
                       help="worker processes on this machine (default: the CPUs available; "
                            "1 solves in this process)")
    where.add_argument("--dask", metavar="ADDRESS", help="run the jobs on the Dask "
                       "scheduler at tcp://HOST:PORT (needs the distributed extra; the files' "
                       "bytes are sent, no shared file system is needed; only a cluster you "
                       "trust: Dask unpickles what it sends back)")
    batch_cmd.add_argument("--time-limit-per-job", type=_positive_seconds, metavar="SECONDS",
                           help="seconds for each job's solve (its status is then 'unknown' "
                                "when reached)")
    batch_cmd.set_defaults(run=_batch)


def _add_serve(commands: Any) -> None:
    serve = commands.add_parser("serve", help="the JSON API and the operator's console in a "
                                "browser (needs the serve extra)")
    serve.add_argument("--store", default="kfsem-store", help="the folder of stored models, "
                       "one version per file, never overwritten (default: ./kfsem-store)")
    serve.add_argument("--host", default="127.0.0.1", help="the address to listen on "
                       "(default 127.0.0.1: this machine only; any other needs a token)")
    serve.add_argument("--port", type=int, default=8000, help="the port (default 8000; 0: "
                       "any free one, printed)")
    serve.add_argument("--token", default=None, help="require 'Authorization: Bearer TOKEN' "
                       f"on every /api request (default: the environment's {TOKEN_VARIABLE})")
    serve.add_argument("--workers", type=_positive_int, default=2, help="worker processes "
                       "(default 2); more requests wait for a free one")
    serve.add_argument("--queue", type=_positive_int, default=64, metavar="N", help="how many "
                       "requests may wait for a worker (default 64); more get 503 at once")
    serve.add_argument("--time-limit", type=_positive_seconds, default=30.0, metavar="SECONDS",
                       help="the most a request may take from its arrival, waiting for a "
                            "worker included (default 30); one cut there answers status unknown")
    serve.add_argument("--max-body", type=_positive_int, default=64 * 2**20, metavar="BYTES",
                       help="the largest request body (default 64 MiB)")
    serve.add_argument("--log-level", default="warning",
                       choices=["critical", "error", "warning", "info", "debug"])
    serve.set_defaults(run=_serve)


def _add_engine(command: argparse.ArgumentParser) -> None:
    command.add_argument("--engine", choices=("auto", "cp-sat", "search"), default="auto",
                         help="how groupings are searched for: auto (numpy propagation "
                              "first, CP-SAT when it gives up; the default), cp-sat (CP-SAT "
                              "alone) or search (the propagation search alone); every "
                              "engine gives the same answer")


def _add_time_limit(command: argparse.ArgumentParser) -> None:
    command.add_argument("--time-limit", type=_positive_seconds, metavar="SECONDS",
                         help="seconds for the whole command, set-up included (exit 3 when "
                              "reached before an answer)")


def _parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = _Parser(prog="kfsem", description="Learn tasks from keyframe demonstrations "
                     "and reproduce them in new scenes.")
    parser.add_argument("--version", action="version", version=f"kfsem {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    learn_cmd = commands.add_parser("learn", help="learn a task model and save it")
    learn_cmd.add_argument("demonstrations", help="a kfsem.demonstrations/1 JSON file (- for "
                           "standard input)")
    learn_cmd.add_argument("-o", "--output", required=True, help="the model file to write")
    rules = learn_cmd.add_mutually_exclusive_group()
    rules.add_argument("--config", help="LearningConfig settings: a JSON object such as "
                       "'{\"range_rule\": \"min_max\", \"w_max\": 0.03}', or the path of a "
                       "file holding one")
    rules.add_argument("--paper", action="store_true", help="learn by the paper's rules "
                       "(LearningConfig.paper(): mean +- 2 sigma ranges, no noise allowance, "
                       "unanimity), which reproduce its tables; default: the library's rules")
    learn_cmd.add_argument("--force", action="store_true", help="replace an existing output")
    learn_cmd.set_defaults(run=_learn)
    ask_cmd = commands.add_parser("ask", help="answer the model's questions (what the "
                                  "demonstrations cannot tell from chance) and save the "
                                  "refined model")
    ask_cmd.add_argument("model", help="a task model written by `kfsem learn` (- for "
                         "standard input)")
    ask_cmd.add_argument("-o", "--output", required=True, help="the refined model file to write")
    about = ask_cmd.add_mutually_exclusive_group()
    about.add_argument("--demonstrations", metavar="FILE", help="the demonstrations the model "
                       "was learned from: ask first what changes their scenes' groupings "
                       "most, and only that (default without --scene: every doubt, likeliest "
                       "chance first)")
    about.add_argument("--scene", metavar="FILE", help="ask \"Would this grouping also do?\" "
                       "about this scene's groupings that only doubts refuse: one doubt alone "
                       "first, then several together")
    ask_cmd.add_argument("--every-question", action="store_true", help="with --demonstrations, "
                         "also ask about doubts that change none of their groupings")
    ask_cmd.add_argument("--answers", metavar="FILE", help="answer from a JSON object "
                         "{about: \"yes\" | \"no\"} instead of the terminal (about: a "
                         "doubt as the model's 'doubtful' list names it)")
    ask_cmd.add_argument("--force", action="store_true", help="replace an existing output")
    ask_cmd.set_defaults(run=_ask)
    solve_cmd = commands.add_parser("solve", help="choose objects and targets in a scene")
    solve_cmd.add_argument("model", help="a task model written by `kfsem learn` (- for "
                           "standard input)")
    solve_cmd.add_argument("scene", help="a kfsem.scene/1 JSON file (- for standard input)")
    solve_cmd.add_argument("--all", action="store_true", help="every grouping, in order")
    solve_cmd.add_argument("--limit", type=_positive_int,
                           help="at most this many groupings (implies --all)")
    solve_cmd.add_argument("--repeat", type=_positive_int, nargs="?", const=0, default=None,
                           metavar="N", help="plan the most repetitions of the task in the "
                           "scene (at most N), in execution order")
    solve_cmd.add_argument("--format", choices=("text", "ros"), default="text",
                           help="ros: print the targets as ROS messages (a PoseArray; per "
                                "target a PoseStamped, its gripper state and /tf_static "
                                "frame) in JSON (default: text)")
    solve_cmd.add_argument("--bag", metavar="OUT", help="also write the targets into a new ROS "
                           "2 MCAP bag (/kfsem/targets, /kfsem/target, /kfsem/gripper, "
                           "/kfsem/tool_frame, /tf_static; needs the ros extra); never "
                           "overwrites")
    targets = solve_cmd.add_argument_group("targets for a robot")
    targets.add_argument("--approach", type=_metres, metavar="METRES",
                         help="also give each target's approach pose (pre-grasp, "
                              "pre-place): the target moved METRES along the tool's "
                              "--approach-axis (default: no approach poses)")
    targets.add_argument("--approach-axis", choices=tuple(APPROACH_AXES),
                         help="the tool-frame axis the approach pose lies "
                         "along (default -z: backed off from a gripper that approaches "
                         "along its +z; write --approach-axis=-x for a minus sign)")
    targets.add_argument("--start-time", type=_ros_time, metavar="SECONDS",
                         help="ROS time of the first message of --bag and --format ros, "
                              "seconds since 1970 or now (default: the scene's stamp; a "
                              "scene without one starts at 0, 1970-01-01, with a note on "
                              "standard error); targets follow 1 s apart")
    solve_cmd.add_argument("--export-model", metavar="FILE", help="also write the task in the "
                           "scene as a self-contained CP-SAT model (protobuf text, every "
                           "constraint a named assumption) to solve without kfsem; never "
                           "overwrites")
    solve_cmd.add_argument("--plausibility", action="store_true", help="also say how many "
                           "readings of the demonstrations (their doubts kept or dropped) "
                           "accept the grouping, and list the groupings only some accept, "
                           "most plausible first")
    _add_objective(solve_cmd)
    _add_rules(solve_cmd)
    _add_time_limit(solve_cmd)
    _add_engine(solve_cmd)
    solve_cmd.add_argument("--json", action="store_true",
                           help="print JSON: Solution.to_dict(), with --all an object with "
                                "status, complete, count, groupings and explanation, with "
                                "--repeat RepetitionPlan.to_dict()")
    solve_cmd.set_defaults(run=_solve)
    explain_cmd = commands.add_parser("explain", help="why a scene has no grouping")
    explain_cmd.add_argument("model")
    explain_cmd.add_argument("scene")
    _add_rules(explain_cmd)
    _add_time_limit(explain_cmd)
    _add_engine(explain_cmd)
    explain_cmd.add_argument("--json", action="store_true", help="print Explanation.to_dict() "
                             "(with --fix, its 'corrections' too)")
    explain_cmd.add_argument("--cores", type=_positive_int, metavar="N", help="also list up to "
                             "N minimal cores: every independent reason, not just one")
    explain_cmd.add_argument("--fix", type=_positive_int, nargs="?", const=1, default=None,
                             metavar="N", help="also say which learned constraints to relax, "
                             "and which attribute values of the scene to change, so that the "
                             "scene has a grouping (up to N of each, fewest first; default 1)")
    explain_cmd.set_defaults(run=_explain)
    show = commands.add_parser("show", help="draw a task model (and a solved scene), or "
                               "record learning and reproduction to watch in Foxglove or RViz")
    show.add_argument("model")
    show.add_argument("--scene", help="also draw this scene from above, solved or explained")
    show.add_argument("-o", "--output", required=True, help="a .png or .svg file to write "
                      "(with --3d, an .html file; a .mcap file: a recording to watch)")
    show.add_argument("--demonstrations", metavar="DEMOS", help="with -o FILE.mcap: the "
                      "demonstrations the model was learned from, each keyframe one second "
                      "of the recording, kept or dropped, then the scene (needs the ros extra)")
    show.add_argument("--grouping", type=_positive_int, metavar="N", help="draw the scene's "
                      "N-th grouping in the documented order (default: the first)")
    show.add_argument("--3d", dest="three_d", action="store_true",
                      help="an interactive 3-D view of the scene in one HTML file (needs "
                           "the view extra: plotly)")
    show.add_argument("--plotly-js", type=_plotly_js, metavar="inline|cdn|beside|PATH",
                      help="with --3d, where the page loads plotly's script from: inline "
                           "(the default: in the file, about 5 MB, opens offline), cdn "
                           "(plotly's CDN: a file of a few kB that needs the network), beside "
                           "(a plotly.min.js written next to the HTML file) or the PATH of a "
                           "local copy of plotly.min.js (referenced relative to the HTML file)")
    show.add_argument("--force", action="store_true", help="replace an existing output")
    show.set_defaults(run=_show)
    validate = commands.add_parser("validate", help="check demonstrations, scene and model "
                                   "files and say what is wrong where")
    validate.add_argument("files", nargs="+", metavar="FILE", help="a kfsem.demonstrations/1, "
                          "kfsem.scene/1 or kfsem.model/1 JSON file, known by its 'format' "
                          "field (- for standard input)")
    validate.set_defaults(run=_validate)
    _add_import_bag(commands)
    _add_bag_info(commands)
    _add_batch(commands)
    _add_serve(commands)
    demo = commands.add_parser("demo", help="learn and reproduce every bundled instance")
    demo.add_argument("--instances", default=None,
                      help="folder of task folders (default: the bundled instances)")
    demo.add_argument("--limit", type=_positive_int, default=10_000,
                      help="count at most this many alternatives per scene")
    demo.set_defaults(run=_demo)
    for command in commands.choices.values():  # for usage errors found after parsing
        command.set_defaults(command_parser=command)
    return parser
