"""Issue 24, item 9 (options silently ignored), and the usage side of item 8 (outputs).

Every subcommand's options were gone through (learn, solve, explain, show, batch,
import-bag, validate, demo; docs/cli.md, "Options that go together" lists the outcome).
A combination that a command would have ignored, or a ``-`` given as an output (which
wrote a file called ``-``), is refused with exit 2 and a usage message naming the options,
before any file is read or written; the combinations that can be carried out do what they
say. The kill -9 tests of the outputs are in test_kill_outputs.py.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

from kfsem_csp import enumerate_groupings, load_model, load_scene
from kfsem_csp.cli import main

ROOT = Path(__file__).resolve().parent.parent
MODEL = str(ROOT / "models" / "stacking.json")
DEMOS = str(ROOT / "instances" / "stacking" / "demonstrations.json")
SCENE = str(ROOT / "instances" / "stacking" / "scenes" / "case2.json")
INFEASIBLE = str(ROOT / "instances" / "stacking" / "scenes" / "case1.json")
SCENES = str(ROOT / "instances" / "stacking" / "scenes")
BAG = ["import-bag", "in.mcap", "-o", "out.json", "--base-frame", "world"]
DEMONSTRATIONS = [*BAG, "--gripper-topic", "/gripper", "--schema", "color=discrete",
                  "--attributes", "side.yaml"]
SCENE_IMPORT = [*BAG, "--scene", "--attributes", "side.yaml"]

# name -> (arguments, the usage message); each was exit 0 (or a file called '-') before
REFUSED = {
    "solve_all_bag": (["solve", MODEL, SCENE, "--all", "--bag", "out"],
                      "--bag cannot be combined with --all"),
    "solve_limit_bag": (["solve", MODEL, SCENE, "--limit", "2", "--bag", "out"],
                        "--bag cannot be combined with --limit"),
    "solve_repeat_bag": (["solve", MODEL, SCENE, "--repeat", "--bag", "out"],
                         "--bag cannot be combined with --repeat"),
    "solve_all_format_ros": (["solve", MODEL, SCENE, "--all", "--format", "ros"],
                             "--format ros cannot be combined with --all"),
    "solve_limit_format_ros": (["solve", MODEL, SCENE, "--limit", "1", "--format", "ros"],
                               "--format ros cannot be combined with --limit"),
    "solve_repeat_format_ros": (["solve", MODEL, SCENE, "--repeat", "2", "--format", "ros"],
                                "--format ros cannot be combined with --repeat"),
    "solve_format_ros_json": (["solve", MODEL, SCENE, "--format", "ros", "--json"],
                              "--format ros cannot be combined with --json"),
    "solve_repeat_all": (["solve", MODEL, SCENE, "--repeat", "--all"],
                         "--repeat cannot be combined with --all"),
    "solve_repeat_limit": (["solve", MODEL, SCENE, "--repeat", "--limit", "3"],
                           "--repeat cannot be combined with --limit"),
    "solve_start_without_travel": (["solve", MODEL, SCENE, "--start", "0,0,1"],
                                   "--start needs --objective travel"),
    "solve_start_with_another_objective": (
        ["solve", MODEL, SCENE, "--objective", "not-in-goal", "--start", "0,0,1"],
        "--start needs --objective travel"),
    "solve_base_without_base_distance": (
        ["solve", MODEL, SCENE, "--objective", "travel", "--base", "1,0,0"],
        "--base needs --objective base-distance"),
    "solve_bag_to_stdout": (["solve", MODEL, SCENE, "--bag", "-"], "--bag -: outputs are "
                            "written to files, not to standard output"),
    "learn_output_to_stdout": (["learn", DEMOS, "-o", "-"], "-o -: outputs are written"),
    "show_output_to_stdout": (["show", MODEL, "-o", "-"], "-o -: outputs are written"),
    "batch_output_to_stdout": (["batch", MODEL, "--scenes", SCENES, "-o", "-"],
                               "-o -: outputs are written"),
    "import_bag_output_to_stdout": ([*DEMONSTRATIONS[:3], "-", *DEMONSTRATIONS[4:]],
                                    "-o -: outputs are written"),
    "show_3d_without_scene": (["show", MODEL, "--3d", "-o", "out.html"],
                              "--3d needs --scene"),
    "show_grouping_without_scene": (["show", MODEL, "--grouping", "2", "-o", "out.png"],
                                    "--grouping needs --scene"),
    "import_scene_with_bag_attributes": ([*BAG, "--scene", "--bag-attributes", "s.yaml"],
                                         "--bag-attributes cannot be combined with --scene"),
    "import_time_without_scene": ([*DEMONSTRATIONS, "--time", "2"], "--time needs --scene"),
    "import_keyframe_topic_without_keyframes_topic": (
        [*DEMONSTRATIONS, "--keyframe-topic", "/k"], "--keyframe-topic needs --keyframes topic"),
    "import_keyframes_topic_without_its_topic": (
        [*DEMONSTRATIONS, "--keyframes", "topic"], "--keyframes topic needs --keyframe-topic"),
    "import_rest_seconds_without_keyframes_rest": (
        [*DEMONSTRATIONS, "--keyframes", "gripper", "--rest-seconds", "2"],
        "--rest-seconds needs --keyframes rest"),
    **{f"import_scene_with_{option.strip('-').replace('-', '_')}": (
        [*SCENE_IMPORT, option, *value], f"{option} cannot be combined with --scene")
       for option, value in (("--tool-frame", ["tool"]), ("--ee-topic", ["/ee"]),
                             ("--gripper-topic", ["/g"]), ("--gripper-threshold", ["0.5"]),
                             ("--gripper-closed-above", []), ("--keyframes", ["gripper"]),
                             ("--gripper-joint", ["finger"]),
                             ("--gripper-min-duration", ["0.5"]),
                             ("--keyframe-topic", ["/k"]), ("--rest-seconds", ["1"]),
                             ("--schema", ["color=discrete"]))},
}


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_an_ignored_option_combination_is_a_usage_error(name, capsys, tmp_path,
                                                        monkeypatch):
    arguments, message = REFUSED[name]
    monkeypatch.chdir(tmp_path)  # relative outputs land here; none may be written
    with pytest.raises(SystemExit) as stopped:
        main(arguments)
    err = capsys.readouterr().err
    assert stopped.value.code == 2
    assert f"kfsem: error: {message}" in err and err.startswith("usage: kfsem ")
    assert os.listdir(tmp_path) == []


def run(capsys, *arguments):
    code = main([str(a) for a in arguments])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_start_and_base_with_their_objectives_change_the_cost(capsys):
    near = json.loads(run(capsys, "solve", MODEL, SCENE, "--objective", "travel", "--json")[1])
    far = json.loads(run(capsys, "solve", MODEL, SCENE, "--objective", "travel", "--start",
                         "3,0,0", "--json")[1])
    assert far["cost"] > near["cost"] + 2  # the start is 3 m further from the scene
    base = json.loads(run(capsys, "solve", MODEL, SCENE, "--objective", "base-distance",
                          "--base", "0,4,0", "--json")[1])
    assert base["cost"] > 7  # two objects handled, each about 4 m from the base


def test_a_weight_given_twice_for_one_object_is_refused(capsys):
    code, _, err = run(capsys, "solve", MODEL, SCENE, "--weight", "O1=1", "--weight", "O1=2")
    assert code == 2 and "--weight 'O1=2': O1 has a weight already" in err


def test_format_ros_with_an_objective_prints_the_cheapest_groupings_messages(capsys):
    code, out, _ = run(capsys, "solve", MODEL, SCENE, "--objective", "travel", "--format", "ros")
    solved = json.loads(run(capsys, "solve", MODEL, SCENE, "--objective", "travel", "--json")[1])
    assert code == 0
    assert [t["group"] for t in json.loads(out)["targets"]] == [
        t["group"] for t in solved["targets"]]


@pytest.mark.parametrize("scene", [SCENE, INFEASIBLE])
def test_bag_that_exists_is_refused_before_solving(capsys, tmp_path, scene):
    (tmp_path / "out").mkdir()
    code, out, err = run(capsys, "solve", MODEL, scene, "--bag", tmp_path / "out")
    assert code == 2 and "exists already; it is never overwritten" in err and out == ""


def test_bag_of_a_scene_without_grouping_says_none_was_written(capsys, tmp_path):
    code, out, err = run(capsys, "solve", MODEL, INFEASIBLE, "--bag", tmp_path / "out")
    assert code == 1 and "no grouping exists" in out
    assert f"no bag written to '{tmp_path / 'out'}': there are no targets" in err
    assert os.listdir(tmp_path) == []


def test_show_3d_draws_the_grouping_asked_for(capsys, tmp_path):
    pytest.importorskip("plotly")
    pairs = str(ROOT / "instances" / "stacking" / "scenes" / "two_pairs.json")
    groupings = list(enumerate_groupings(load_model(MODEL), load_scene(pairs)))
    assert len(groupings) == 2
    for number, grouping in enumerate(groupings, start=1):
        output = tmp_path / f"g{number}.html"
        assert run(capsys, "show", MODEL, "--scene", pairs, "--3d", "--grouping", number,
                   "-o", output)[0] == 0
        labelled = set(re.findall(r'"(O\d+) \[(c\d+)\]"', output.read_text(encoding="utf-8")))
        assert labelled == {(o, g) for g, o in grouping.assignment.items()}
    code, _, err = run(capsys, "show", MODEL, "--scene", pairs, "--3d", "--grouping", 3,
                       "-o", tmp_path / "g3.html")
    assert code == 2 and "no grouping 3" in err
