"""The bag layout record (issue 25, "io/bags.py cut along its seams"; no item of issue 24).

A :class:`BagLayout` replaces the layout keywords of the bag functions: it checks itself on
construction (naming the field and its ``kfsem import-bag`` option), gives what the keywords
give, and the gripper is decoded in ``io/gripper.py`` (its fields: issue 27). The bags are
the small ones of ``test_bags.py``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rosbags")

from test_bags import CHAIN, CUBE, chain_bag  # noqa: E402

from kfsem_csp import InputFormatError  # noqa: E402
from kfsem_csp.io.bags import (  # noqa: E402
    BagLayout,
    demonstration_from_bag,
    demonstrations_document_from_bags,
    scene_document_from_bag,
)

LAYOUT = {k: v for k, v in CHAIN.items() if k != "attributes"}


@pytest.fixture(scope="module")
def chain(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("layout") / "chain.mcap"
    chain_bag(path)
    return path


def test_a_layout_reads_what_its_fields_as_keywords_read(chain: Path) -> None:
    layout = BagLayout(**LAYOUT)
    assert demonstration_from_bag(chain, layout, attributes=CUBE) == \
        demonstration_from_bag(chain, **CHAIN)
    again = demonstrations_document_from_bags([chain], layout, schema={"color": "discrete"},
                                              attributes=CUBE)
    assert again["frame"] == "world" and again["demonstrations"] == [
        demonstration_from_bag(chain, **CHAIN)]
    assert scene_document_from_bag(chain, layout, attributes=CUBE) == \
        scene_document_from_bag(chain, base_frame="world", attributes=CUBE)


def test_a_layout_is_frozen_and_keeps_object_frames_as_a_tuple() -> None:
    layout = BagLayout(base_frame="world", object_frames=["cube", "ball"])
    assert layout.object_frames == ("cube", "ball")
    with pytest.raises(dataclasses.FrozenInstanceError):
        layout.base_frame = "map"  # type: ignore[misc]


@pytest.mark.parametrize(("fields", "message"), [
    ({"base_frame": ""}, r"base_frame is ''"),
    ({"base_frame": 3}, r"base_frame is 3"),
    ({"tool_frame": "tool", "ee_topic": "/ee"}, r"exactly one of tool_frame"),
    ({"gripper_threshold": math.nan}, r"gripper_threshold is nan"),
    ({"gripper_threshold": "0.5"}, r"gripper_threshold is '0.5'"),
    ({"gripper_threshold": (0.01, 0.02, 0.03)}, r"gripper_threshold is \(0.01, 0.02, 0.03\)"),
    ({"gripper_threshold": (0.03, 0.01)}, r"close_at <= open_at is needed"),
    ({"gripper_min_duration": math.inf}, r"gripper_min_duration is inf"),
    ({"gripper_joints": [""]}, r"gripper_joints holds ''"),
    ({"gripper_joints": 3}, r"gripper_joints is int"),
    ({"gripper_closed_below": 1}, r"gripper_closed_below is 1"),
    ({"keyframes": "sometimes"}, r"keyframes is 'sometimes'"),
    ({"keyframe_topic": "/k"}, r"keyframe_topic goes with"),
    ({"keyframes": "topic"}, r"keyframe_topic goes with"),
    ({"rest_seconds": 0}, r"rest_seconds must be > 0"),
    ({"rest_seconds": "1"}, r"rest_seconds must be > 0"),
    ({"rest_angle": -1.0}, r"rest_tolerance and rest_angle >= 0 \(got 1.0, 0.002, -1.0\)"),
    ({"object_frames": "cube"}, r"object_frames is the string 'cube'"),
    ({"object_frames": 3}, r"object_frames is int"),
    ({"object_frames": ["cube", ""]}, r"object_frames holds ''"),
    ({"object_frames": ["cube"], "object_topic": "/objects"}, r"both object_frames"),
    ({"clock": "wall"}, r"clock is 'wall'"),
    ({"tf_max_gap": 0}, r"tf_max_gap is 0\. Give a positive number of seconds"),
    ({"tf_max_gap": math.nan}, r"tf_max_gap is nan"),
    ({"tf_max_gap": "1"}, r"tf_max_gap is '1'"),
    ({"strict": "yes"}, r"strict is 'yes'\. Give True or False"),
])
def test_a_bad_layout_is_refused_on_construction(fields: dict[str, Any], message: str) -> None:
    with pytest.raises(InputFormatError, match=message):
        BagLayout(**{"base_frame": "world", **fields})


@pytest.mark.parametrize(("fields", "flag", "parameter"), [
    ({"base_frame": ""}, "--base-frame", "base_frame"),
    ({"tool_frame": "tool", "ee_topic": "/ee"}, "--tool-frame", "tool_frame"),
    ({"keyframes": "topic"}, "--keyframe-topic", "keyframe_topic"),
    ({"object_frames": ["cube"], "object_topic": "/objects"}, "--object-frame", "object_frames"),
    ({"rest_seconds": 0}, "--rest-seconds", "rest_seconds"),
    ({"tf_max_gap": -1.0}, "--tf-max-gap", "tf_max_gap"),
    ({"gripper_joints": ("a", "a")}, "--gripper-joint", "gripper_joints"),
    ({"gripper_threshold": (0.03, 0.01)}, "--gripper-threshold", "gripper_threshold"),
    ({"gripper_min_duration": -1}, "--gripper-min-duration", "gripper_min_duration"),
])
def test_a_layout_error_names_flags_on_the_command_line_and_parameters_in_python(
        fields: dict[str, Any], flag: str, parameter: str) -> None:
    from kfsem_csp.io.bag_layout import command_line_names

    with command_line_names(), pytest.raises(InputFormatError) as cli:
        BagLayout(**{"base_frame": "world", **fields})
    with pytest.raises(InputFormatError) as python:
        BagLayout(**{"base_frame": "world", **fields})
    assert flag in str(cli.value) and parameter not in str(cli.value)
    assert parameter in str(python.value) and flag not in str(python.value)


@pytest.mark.parametrize(("fields", "message"), [
    ({"gripper_threshold": math.nan}, "gripper_threshold"),  # read every state as open
    ({"base_frame": 3}, "base_frame"),  # AttributeError: no startswith
    ({"rest_seconds": "1", "keyframes": "rest"}, "rest_seconds"),  # TypeError: '>' on str
    ({"object_frames": [3]}, "object_frames"),  # AttributeError: no startswith
])
def test_bad_layout_keywords_are_refused_not_read_or_crashed_on(chain: Path,
                                                                fields: dict[str, Any],
                                                                message: str) -> None:
    with pytest.raises(InputFormatError, match=message):
        demonstration_from_bag(chain, **{**CHAIN, **fields})


def test_a_demonstration_needs_an_end_effector_and_a_gripper_topic(chain: Path) -> None:
    with pytest.raises(InputFormatError, match=r"bag '.*chain.mcap': give exactly one of"):
        demonstration_from_bag(chain, BagLayout(base_frame="world", gripper_topic="/gripper"),
                               attributes=CUBE)
    with pytest.raises(InputFormatError, match=r"gripper_topic is required"):
        demonstration_from_bag(chain, BagLayout(base_frame="world", tool_frame="tool"),
                               attributes=CUBE)


def test_a_layout_and_its_fields_as_keywords_do_not_go_together(chain: Path) -> None:
    with pytest.raises(InputFormatError, match=r"both a BagLayout and its field\(s\) clock"):
        demonstration_from_bag(chain, BagLayout(**LAYOUT), attributes=CUBE, clock="bag")
    with pytest.raises(InputFormatError, match="not a BagLayout"):
        demonstration_from_bag(chain, LAYOUT, attributes=CUBE)  # type: ignore[arg-type]


def test_a_scene_takes_only_its_own_fields_as_keywords(chain: Path) -> None:
    with pytest.raises(TypeError, match="tool_frame"):
        scene_document_from_bag(chain, base_frame="world", tool_frame="tool", attributes=CUBE)


def test_the_gripper_is_decoded_against_the_layouts_thresholds() -> None:
    from kfsem_csp.io.gripper import Band, closed_states

    positions = [0.0, 0.04, 0.08, 0.04]
    layout = BagLayout(**LAYOUT)  # one threshold, 0.04: inside it the state is kept
    assert closed_states(positions, Band(*layout.gripper_band, True)) == [
        True, True, False, False]
    above = BagLayout(**{**LAYOUT, "gripper_closed_below": False})
    assert closed_states(positions, Band(*above.gripper_band, False)) == [
        False, False, True, True]


def test_kfsem_import_bag_refuses_a_nan_gripper_threshold(chain: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    from kfsem_csp.cli import main

    (tmp_path / "cube.json").write_text('{"cube": {}}', encoding="utf-8")
    out = tmp_path / "demos.json"
    code = main(["import-bag", str(chain), "-o", str(out), "--base-frame", "world",
                 "--tool-frame", "tool", "--gripper-topic", "/gripper", "--gripper-threshold",
                 "nan", "--attributes", str(tmp_path / "cube.json"), "--schema=color=discrete"])
    assert code == 2 and not out.exists()
    assert "--gripper-threshold" in capsys.readouterr().err


def test_an_undeclared_sidecar_attribute_names_the_flag_that_declares_it(
        chain: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from kfsem_csp.cli import main

    (tmp_path / "cube.json").write_text('{"cube": {"attributes": {"color": "red", "size": 0.04}}}',
                                        encoding="utf-8")
    out = tmp_path / "demos.json"
    code = main(["import-bag", str(chain), "-o", str(out), "--base-frame", "world",
                 "--tool-frame", "tool", "--gripper-topic", "/gripper",
                 "--attributes", str(tmp_path / "cube.json"), "--schema=color=discrete"])
    err = capsys.readouterr().err
    assert code == 2 and not out.exists()
    assert "sidecar object 'cube': attribute 'size' is not declared in --schema" in err
    assert "--schema size=discrete or size=continuous" in err
    assert "\"attributes\"" not in err and "file '" not in err
    sidecar = {"cube": {"attributes": {"color": "red", "size": 0.04}}}
    with pytest.raises(InputFormatError, match=r"not declared in schema \(declared: color\)"):
        demonstrations_document_from_bags([chain], BagLayout(**LAYOUT),
                                          schema={"color": "discrete"}, attributes=sidecar)


def test_a_missing_object_frame_names_the_flag_on_the_command_line(
        chain: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from kfsem_csp.cli import main

    (tmp_path / "cube.json").write_text('{"cube": {}}', encoding="utf-8")
    code = main(["import-bag", str(chain), "-o", str(tmp_path / "demos.json"), "--base-frame",
                 "world", "--tool-frame", "tool", "--gripper-topic", "/gripper",
                 "--object-frame", "ghost", "--attributes", str(tmp_path / "cube.json"),
                 "--schema=color=discrete"])
    err = capsys.readouterr().err
    assert code == 2 and "--object-frame" in err and "object_frames" not in err
