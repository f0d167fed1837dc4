"""Lab-wide sidecars (issue 27, item 4): one object file for a whole motion-capture set-up.

The objects of the sidecar that a bag holds are used, the others are left out of that
demonstration or scene and reported once per bag (a note); ``strict`` keeps every sidecar
object required. An object named in ``object_frames`` must be in the bag, a bag with none of
the sidecar's objects is refused, and a PoseArray (matched to the sidecar by position) stays
strict. The bags are written with rosbags' writers (``test_bags.BagWriter``).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("rosbags")

from test_bags import SECOND, BagWriter, pose  # noqa: E402

from kfsem_csp import InputFormatError  # noqa: E402
from kfsem_csp.cli import main  # noqa: E402
from kfsem_csp.io.bag_notes import collected_notes  # noqa: E402
from kfsem_csp.io.bags import (  # noqa: E402
    demonstration_from_bag,
    demonstrations_from_bags,
    scene_from_bag,
)

LAB = {"red_cube": {"attributes": {"color": "red"}},
       "blue_cube": {"attributes": {"color": "blue"}},
       "green_cube": {"attributes": {"color": "green"}},
       "yellow_ball": {"attributes": {"color": "yellow"}}}
DEMO = {"base_frame": "world", "tool_frame": "tool", "gripper_topic": "/gripper"}


def lab_bag(path: Path, objects: tuple[str, ...] = ("red_cube", "blue_cube")) -> None:
    """The tool and ``objects`` (children of 'mocap') at 0..2 s; the gripper closes at 1 s;
    'island' is a frame in a tree of its own."""
    with BagWriter(path, "mcap") as bag:
        bag.tf(0, [("world", "mocap", pose(0.0, 0.0, 0.1)), ("table", "island", pose(0, 0, 0))],
               static=True)
        for k in range(3):
            edges = [("world", "tool", pose(0.1 * k, 0.0, 0.3))]
            edges += [("mocap", o, pose(0.2 * n, 0.5, 0.02)) for n, o in enumerate(objects)]
            bag.tf(k * SECOND, edges)
            bag.boolean(k * SECOND, k == 1)


def test_a_lab_wide_sidecar_uses_the_objects_a_bag_holds_and_reports_the_others(
        tmp_path: Path) -> None:
    lab_bag(tmp_path / "first.mcap")
    lab_bag(tmp_path / "second.mcap", ("green_cube", "blue_cube"))
    with collected_notes() as notes:
        demos = demonstrations_from_bags(tmp_path, schema={"color": "discrete"},
                                         attributes=LAB, **DEMO)
    first, second = demos.demonstrations
    assert first.object_ids == ("blue_cube", "red_cube")  # in natural_key order
    assert second.object_ids == ("blue_cube", "green_cube")
    assert [str(n) for n in notes] == [  # once per bag, not once per keyframe
        f"bag '{tmp_path / 'first.mcap'}': sidecar object(s) green_cube, yellow_ball are not "
        "in its /tf or /tf_static, so left out of this demonstration",
        f"bag '{tmp_path / 'second.mcap'}': sidecar object(s) red_cube, yellow_ball are not "
        "in its /tf or /tf_static, so left out of this demonstration"]
    # strict: every sidecar object must be seen, as before
    with pytest.raises(InputFormatError, match=r"sidecar object frame\(s\) 'green_cube', "
                                               r"'yellow_ball' never seen in /tf or /tf_static "
                                               r"\(frames seen: .*\)\. .*without strict"):
        demonstration_from_bag(tmp_path / "first.mcap", attributes=LAB, strict=True, **DEMO)
    # an object named in object_frames must be seen, strict or not
    with pytest.raises(InputFormatError, match=r"object frame\(s\) 'green_cube' never seen.*"
                                               r"leave them out of object_frames"):
        demonstration_from_bag(tmp_path / "first.mcap", attributes=LAB,
                               object_frames=["red_cube", "green_cube"], **DEMO)


def test_a_bag_with_none_of_the_sidecar_objects_is_refused(tmp_path: Path) -> None:
    lab_bag(tmp_path / "other.mcap", ("pen", "cup"))
    with pytest.raises(InputFormatError, match=r"holds none of the sidecar's objects: object "
                                               r"frame\(s\) 'red_cube', 'blue_cube', "
                                               r"'green_cube', 'yellow_ball' never seen"):
        demonstration_from_bag(tmp_path / "other.mcap", attributes=LAB, **DEMO)
    with pytest.raises(InputFormatError, match="holds none of the sidecar's objects"):
        scene_from_bag(tmp_path / "other.mcap", base_frame="world", attributes=LAB)


def test_a_lab_wide_sidecar_for_a_scene(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "now.mcap"
    lab_bag(path)
    with collected_notes() as notes:
        scene = scene_from_bag(path, base_frame="world", attributes=LAB)
    assert scene.object_ids == ("blue_cube", "red_cube")
    assert [n.text for n in notes] == ["sidecar object(s) green_cube, yellow_ball are not in "
                                       "its /tf or /tf_static, so left out of this scene"]
    # a frame the bag holds but not connected to the base frame stays an error
    with pytest.raises(InputFormatError, match="frame 'island' has no transform path to the "
                                               "base frame 'world' at 2.000 s after the bag's "
                                               "start"):
        scene_from_bag(path, base_frame="world", attributes={**LAB, "island": {}})
    sidecar = tmp_path / "lab.json"
    sidecar.write_text(json.dumps(LAB), encoding="utf-8")
    command = ["import-bag", str(path), "--scene", "--base-frame", "world", "--attributes",
               str(sidecar)]
    assert main([*command, "-o", str(tmp_path / "scene.json")]) == 0
    assert (f"kfsem: note: bag '{path}': sidecar object(s) green_cube, yellow_ball are not in "
            "its /tf or /tf_static, so left out of this scene") in capsys.readouterr().err
    assert main([*command, "-o", str(tmp_path / "strict.json"), "--strict"]) == 2
    err = capsys.readouterr().err
    assert "sidecar object frame(s) 'green_cube', 'yellow_ball' never seen" in err
    assert "without --strict" in err and "strict " not in err.replace("--strict", "")
    assert not (tmp_path / "strict.json").exists()


def test_a_pose_array_cannot_match_a_lab_wide_sidecar(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "array.mcap", "mcap") as bag:
        bag.pose_stamped(0, "world", pose(0, 0, 0.3))
        bag.boolean(0, False)
        bag.pose_array(0, "world", [pose(1, 0, 0), pose(2, 0, 0)])
    with pytest.raises(InputFormatError, match="2 poses but the sidecar lists 4 objects.*a "
                                               "lab-wide sidecar with more objects cannot be "
                                               "matched"):
        demonstration_from_bag(tmp_path / "array.mcap", base_frame="world", ee_topic="/ee",
                               gripper_topic="/gripper", object_topic="/objects",
                               attributes=LAB)
