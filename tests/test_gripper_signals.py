"""Gripper signals as robots publish them (issue 27, items 1-3): decoded by joint name, with
hysteresis and a minimum duration, levels inferred from the signal, or refused.

The realistic bags replay the bundled stacking demonstrations (``test_bags.replay``'s poses)
with the gripper published at 50 Hz as a real one would be: a combined ``/joint_states``
(arm joints first), two fingers with 0.3 mm or 4 mm of Gaussian noise (seeded), fingers
stopped by a 4 cm cube, a slow close, a jittery open plateau. Each must give one keyframe per
real gripper event (plus start and end) and learn the model of the equivalent JSON.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rosbags")

from model_compare import differences  # noqa: E402
from test_bags import (  # noqa: E402
    CHAIN,
    SECOND,
    STACKING,
    BagWriter,
    pose,
    raw,
    sidecar_of,
)

from kfsem_csp import InputFormatError, demonstrations_from_dict, learn  # noqa: E402
from kfsem_csp.io.bag_layout import command_line_names  # noqa: E402
from kfsem_csp.io.bag_notes import collected_notes  # noqa: E402
from kfsem_csp.io.bags import (  # noqa: E402
    BagLayout,
    demonstration_from_bag,
    demonstrations_document_from_bags,
)
from kfsem_csp.io.gripper import (  # noqa: E402
    Band,
    closed_states,
    decode,
    inferred_band,
    signal_levels,
)

STEP = SECOND // 50  # the gripper at 50 Hz
SEGMENT = 2 * SECOND  # each JSON keyframe's pose is held for 2 s
OPEN, CUBE_GRIP = 0.04, 0.02  # per finger: fully open, and stopped by a 4 cm cube
ARM = {f"panda_joint{k}": 0.1 * k for k in range(1, 8)}
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")

Finger = Callable[[float, bool, float], float]  # (seconds into the segment, closed, before)


@pytest.fixture(scope="module")
def stacking() -> dict[str, Any]:
    return json.loads((STACKING / "demonstrations.json").read_text(encoding="utf-8"))


def finger_track(demonstration: dict[str, Any], closed_at: float, slow: bool) -> np.ndarray:
    """One finger's position every STEP: open, or ``closed_at`` while the JSON says closed;
    a change takes 1 s with ``slow`` (starting at its keyframe), else one step."""
    states = [k["gripper"] == "closed" for k in demonstration["keyframes"]]
    per_segment = SEGMENT // STEP
    track = []
    for k, closed in enumerate(states):
        before = states[k - 1] if k else closed
        start, end = (closed_at if before else OPEN), (closed_at if closed else OPEN)
        for n in range(per_segment):
            share = min(1.0, n * STEP / SECOND) if slow else 1.0
            track.append(start + (end - start) * share)
    return np.array(track)


def realistic_replay(demonstration: dict[str, Any], path: Path, *, noise: float = 0.0,
                     closed_at: float = 0.0, slow: bool = False, jitter: float = 0.0,
                     combined: bool = False, seed: int = 0, kind: str = "mcap") -> None:
    """The demonstration with each keyframe's poses held for 2 s (on /tf every 0.1 s) and
    the two fingers on a JointState at 50 Hz, in a bag of storage ``kind``."""
    rng = np.random.default_rng(seed)
    track = finger_track(demonstration, closed_at, slow)
    fingers = [track + rng.normal(0.0, noise, len(track)) if noise else track.copy()
               for _ in FINGERS]
    if jitter:  # the open plateau alone jitters (a servo hunting around its set point)
        for finger in fingers:
            at_open = np.isclose(track, OPEN)
            finger[at_open] += rng.uniform(-jitter, jitter, int(at_open.sum()))
    topic = "/joint_states" if combined else "/gripper/joint_states"
    with BagWriter(path, kind) as bag:
        for n in range(len(track)):
            when = n * STEP
            if when % (SECOND // 10) == 0:
                keyframe = demonstration["keyframes"][when // SEGMENT]
                edges = [("world", "tool", raw(keyframe["end_effector"]))]
                edges += [("world", o["id"], raw(o["pose"])) for o in keyframe["objects"]]
                bag.tf(when, edges)
            positions = dict(ARM) if combined else {}
            positions.update({name: float(f[n]) for name, f in zip(FINGERS, fingers)})
            bag.joint_state(when, positions, topic)


def equivalent(demonstration: dict[str, Any]) -> dict[str, Any]:
    """The JSON demonstration as gripper keyframes see it: the first keyframe, every one at
    which the gripper changes, and the last again (the end of the recording)."""
    keyframes = demonstration["keyframes"]
    kept = [keyframes[0]] + [k for before, k in zip(keyframes, keyframes[1:])
                             if k["gripper"] != before["gripper"]] + [keyframes[-1]]
    return {"name": demonstration["name"], "keyframes": [
        {**k, "objects": [{key: v for key, v in o.items() if key != "held"}
                          for o in k["objects"]]} for k in kept]}


@pytest.fixture(scope="module")
def equivalent_model(stacking: dict[str, Any]) -> dict[str, Any]:
    """The model the equivalent JSON demonstrations learn (with the tool frame the bags
    name, as the import records it)."""
    document = {"format": "kfsem.demonstrations/1", "frame": stacking["frame"],
                "tool_frame": "tool", "attributes": stacking["attributes"],
                "demonstrations": [equivalent(d) for d in stacking["demonstrations"]]}
    return learn(demonstrations_from_dict(document)).to_dict()


VARIANTS: dict[str, dict[str, Any]] = {
    "combined joint states": {"combined": True},
    "two fingers, 0.3 mm noise": {"noise": 0.0003},
    "two fingers, 4 mm noise": {"noise": 0.004},
    "closed on a 4 cm cube, 4 mm noise": {"noise": 0.004, "closed_at": CUBE_GRIP},
    "slow close": {"slow": True, "noise": 0.0003, "closed_at": CUBE_GRIP},
    "jittery open plateau": {"jitter": 0.003, "noise": 0.0003, "closed_at": CUBE_GRIP},
    "closed empty in one bag, on objects in the others": {
        "noise": 0.0003, "closed_at": (0.0, CUBE_GRIP, 0.025)},
}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_realistic_gripper_signals_give_one_keyframe_per_event_and_the_json_model(
        variant: str, tmp_path: Path, stacking: dict[str, Any],
        equivalent_model: dict[str, Any]) -> None:
    sidecars = {}
    for seed, demonstration in enumerate(stacking["demonstrations"]):
        options = {key: value[seed] if isinstance(value, tuple) else value
                   for key, value in VARIANTS[variant].items()}  # a tuple: one per bag
        realistic_replay(demonstration, tmp_path / f"{demonstration['name']}.mcap",
                         seed=seed, **options)
        sidecars[demonstration["name"]] = sidecar_of(demonstration)
    topic = "/joint_states" if VARIANTS[variant].get("combined") else "/gripper/joint_states"
    layout = BagLayout(base_frame="world", tool_frame="tool", gripper_topic=topic,
                       gripper_joints=FINGERS)  # no thresholds: inferred
    with collected_notes() as notes:
        document = demonstrations_document_from_bags(tmp_path, layout,
                                                     schema=stacking["attributes"],
                                                     bag_attributes=sidecars)
    for got, wanted in zip(document["demonstrations"], stacking["demonstrations"], strict=True):
        assert [k["gripper"] for k in got["keyframes"]] == [
            k["gripper"] for k in equivalent(wanted)["keyframes"]]
    assert sum("levels inferred" in n.text for n in notes) == len(stacking["demonstrations"])
    assert differences(learn(demonstrations_from_dict(document)).to_dict(),
                       equivalent_model) == []


# ------------------------------------------------------------------- the decoding


def test_hysteresis_keeps_the_state_inside_the_band() -> None:
    band = Band(0.03, 0.05, closed_below=True)
    assert closed_states([0.08, 0.04, 0.02, 0.04, 0.06, 0.04], band) == [
        False, False, True, True, False, False]
    above = Band(0.05, 0.03, closed_below=False)
    assert closed_states([0.0, 0.04, 0.06, 0.04, 0.02], above) == [
        False, False, True, True, False]
    assert closed_states([0.035], band) == [True] and closed_states([0.045], band) == [False]


def test_a_short_state_is_dropped_and_a_kept_one_starts_at_its_crossing() -> None:
    times = [k * STEP for k in range(20)]
    closed = [False] * 3 + [True] * 2 + [False] * 5 + [True] * 10  # a 40 ms blip, then a grasp
    decoded = decode(times, closed, min_ns=SECOND // 10)
    assert decoded.short == 1 and decoded.changes == 1
    assert [c for _, c in decoded.states] == [False] * 10 + [True] * 10  # at its first message
    kept = decode(times, closed, min_ns=0)
    assert kept.changes == 3 and kept.shortest_ns == 2 * STEP


def test_levels_of_a_gripper_closing_empty_and_on_a_cube() -> None:
    rng = np.random.default_rng(7)
    opening = np.concatenate([np.full(300, 0.08), np.full(100, 0.0), np.full(200, 0.08),
                              np.full(120, 0.04), np.full(200, 0.08)])  # summed fingers
    noisy = opening + rng.normal(0, 0.0006, len(opening))
    levels = signal_levels(noisy, True, 10)
    assert [round(p.level, 3) for p in levels.plateaus] == [0.08, 0.04, 0.0]
    band = inferred_band(levels, True)  # the middle third between open and the cube's level
    assert band.close_at == pytest.approx(0.04 + 0.04 / 3, abs=1e-3)
    assert band.open_at == pytest.approx(0.08 - 0.04 / 3, abs=1e-3)
    decoded = closed_states(noisy.tolist(), band)
    assert sum(a != b for a, b in zip(decoded, decoded[1:])) == 4  # two closes, two opens


# ------------------------------------------------------------------------ refusals


def signal_bag(path: Path, fingers: list[dict[str, float]], *, topic: str = "/joint_states",
               step: int = STEP) -> None:
    """The tool and a cube fixed on /tf, and one JointState per entry of ``fingers``."""
    with BagWriter(path, "mcap") as bag:
        bag.tf(0, [("world", "tool", pose(0, 0, 0.3)), ("world", "cube", pose(0.5, 0.5, 0.02))],
               static=True)
        for n, positions in enumerate(fingers):
            bag.joint_state(n * step, positions, topic)


def grasp(n: int = 150, width: float = 0.0, noise: float = 0.0, seed: int = 1
          ) -> list[float]:
    """One finger: open, closed for the middle third, open again."""
    rng = np.random.default_rng(seed)
    track = np.array([width if n // 3 <= k < 2 * n // 3 else OPEN for k in range(n)])
    return (track + rng.normal(0, noise, n) if noise else track).tolist()


LAYOUT = {"base_frame": "world", "tool_frame": "tool", "gripper_topic": "/joint_states",
          "attributes": CHAIN["attributes"]}


def test_combined_joint_states_without_gripper_joints_are_refused_listing_the_joints(
        tmp_path: Path) -> None:
    signal_bag(tmp_path / "b.mcap", [{**ARM, FINGERS[0]: v, FINGERS[1]: v} for v in grasp()])
    with pytest.raises(InputFormatError, match=r"topic '/joint_states': the JointState at "
                       r"0.000 s .*has several joints \(panda_joint1, .*panda_finger_joint2\)"
                       r".*Name the finger joint\(s\) with gripper_joints"):
        demonstration_from_bag(tmp_path / "b.mcap", **LAYOUT)
    demo = demonstration_from_bag(tmp_path / "b.mcap", **LAYOUT, gripper_joints=FINGERS)
    assert [k["gripper"] for k in demo["keyframes"]] == ["open", "closed", "open", "open"]


def test_a_missing_joint_or_a_nan_position_is_refused_with_bag_topic_time_and_joint(
        tmp_path: Path) -> None:
    track = [{FINGERS[0]: v, FINGERS[1]: v} for v in grasp()]
    signal_bag(tmp_path / "b.mcap", track)
    with pytest.raises(InputFormatError, match=r"b.mcap', topic '/joint_states': the "
                       r"JointState at 0.000 s .*has no joint 'left_finger' \(its joints: "
                       r"panda_finger_joint1, panda_finger_joint2\)"):
        demonstration_from_bag(tmp_path / "b.mcap", **LAYOUT, gripper_joints=["left_finger"])
    track[61][FINGERS[1]] = float("nan")
    signal_bag(tmp_path / "nan.mcap", track)
    with pytest.raises(InputFormatError, match=r"topic '/joint_states': the JointState at "
                       r"1.220 s .*has the position nan for joint 'panda_finger_joint2'"):
        demonstration_from_bag(tmp_path / "nan.mcap", **LAYOUT, gripper_joints=FINGERS)


def test_a_joint_in_metres_is_no_longer_read_as_always_closed(tmp_path: Path) -> None:
    signal_bag(tmp_path / "b.mcap", [{"finger": v} for v in grasp()])  # one joint: no name
    with collected_notes() as notes:
        demo = demonstration_from_bag(tmp_path / "b.mcap", **LAYOUT)
    assert [k["gripper"] for k in demo["keyframes"]] == ["open", "closed", "open", "open"]
    assert "open 0.04" in notes[0].text and "closed 0 " in notes[0].text
    assert "closes below 0.0133333, opens above 0.0266667" in notes[0].text


def test_a_gripper_that_never_changes_is_refused(tmp_path: Path) -> None:
    signal_bag(tmp_path / "b.mcap", [{"finger": v} for v in grasp(width=CUBE_GRIP)])
    with pytest.raises(InputFormatError, match=r"the gripper is open throughout, so no keyframe"
                       r" is found \(0 change\(s\) kept.*closes below 0.01"):
        demonstration_from_bag(tmp_path / "b.mcap", **LAYOUT, gripper_threshold=0.01)


def test_no_two_clear_levels_are_refused(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    signal_bag(tmp_path / "b.mcap", [{"finger": OPEN + v} for v in rng.normal(0, 0.0003, 150)])
    with pytest.raises(InputFormatError, match=r"topic '/joint_states': the gripper \(its one "
                       r"position\) has no two clear levels: one level only, 0.04.*noise"
                       r".*give the thresholds with gripper_threshold"):
        demonstration_from_bag(tmp_path / "b.mcap", **LAYOUT)


def test_thresholds_inside_the_noise_are_refused_as_changing_implausibly_often(
        tmp_path: Path) -> None:
    # the issue's --gripper-threshold 0.04 (the open value) with 0.3 mm noise: 316 keyframes
    signal_bag(tmp_path / "b.mcap", [{"finger": v} for v in grasp(noise=0.0003)])
    with pytest.raises(InputFormatError, match=r"changes implausibly often: it spends \d+% "
                       r"of the recording \(more than 5%\) in states shorter than "
                       r"gripper_min_duration 0.2 s \(\d+ change\(s\) kept, \d+ shorter "
                       r"state\(s\) ignored"):
        demonstration_from_bag(tmp_path / "b.mcap", **LAYOUT, gripper_threshold=0.04)


def test_a_few_blips_of_heavy_noise_are_ignored_not_refused(tmp_path: Path) -> None:
    # Found by the held-out bag generator: two fingers with 4 mm noise each, stopped by a 5 cm
    # cube, 40 s at 50 Hz. The sum's noise (5.7 mm) reaches past an inferred threshold a few
    # times; those blips are noise the minimum duration is there to ignore, not a reason to
    # refuse the bag, and the levels come from the signal's running median.
    n = 2000
    left, right = (grasp(n, width=0.025, noise=0.004, seed=seed) for seed in (11, 12))
    signal_bag(tmp_path / "b.mcap", [{FINGERS[0]: a, FINGERS[1]: b}
                                     for a, b in zip(left, right)])
    demo = demonstration_from_bag(tmp_path / "b.mcap", **LAYOUT, gripper_joints=FINGERS)
    assert [k["gripper"] for k in demo["keyframes"]] == ["open", "closed", "open", "open"]


def test_a_bool_blip_shorter_than_the_minimum_duration_does_not_count(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "b.mcap", "mcap") as bag:
        bag.tf(0, [("world", "tool", pose(0, 0, 0.3)), ("world", "cube", pose(0.5, 0.5, 0.02))],
               static=True)
        for n in range(100):  # closed for 60 ms at 0.4 s, for 1 s from 1 s
            bag.boolean(n * STEP, 20 <= n < 23 or 50 <= n < 100 - 25)
    with collected_notes() as notes:
        demo = demonstration_from_bag(tmp_path / "b.mcap", **{**LAYOUT, "gripper_topic": "/gripper"})
    assert [k["gripper"] for k in demo["keyframes"]] == ["open", "closed", "open", "open"]
    assert any("1 gripper state(s) shorter than gripper_min_duration 0.2 s ignored" in n.text
               for n in notes)


def test_threshold_pairs_are_checked_and_name_the_flag_on_the_command_line() -> None:
    with pytest.raises(InputFormatError, match=r"gripper_threshold is \(0.05, 0.03\): it closes"
                       r" at 0.05 and opens at 0.03, so close_at <= open_at"):
        BagLayout(base_frame="world", gripper_threshold=(0.05, 0.03))
    assert BagLayout(base_frame="world", gripper_threshold=(0.05, 0.03),
                     gripper_closed_below=False).gripper_band == (0.05, 0.03)
    assert BagLayout(base_frame="world", gripper_threshold=0.04).gripper_band == (0.04, 0.04)
    with command_line_names(), pytest.raises(InputFormatError) as cli:
        BagLayout(base_frame="world", gripper_min_duration=-1)
    assert "--gripper-min-duration is -1" in str(cli.value)
    with pytest.raises(InputFormatError, match="gripper_joints names a joint twice"):
        BagLayout(base_frame="world", gripper_joints=("a", "a"))


# ------------------------------------------------------------------ the command line


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    from kfsem_csp.cli import main

    code = main(args)
    return code, capsys.readouterr().err


@pytest.fixture()
def cube_file(tmp_path: Path) -> Path:
    path = tmp_path / "cube.json"
    path.write_text(json.dumps(CHAIN["attributes"]), encoding="utf-8")
    return path


def import_args(bag: Path, out: Path, cube_file: Path, *extra: str) -> list[str]:
    return ["import-bag", str(bag), "-o", str(out), "--base-frame", "world", "--tool-frame",
            "tool", "--gripper-topic", "/joint_states", "--attributes", str(cube_file),
            "--schema=color=discrete", *extra]


def test_kfsem_import_bag_refusals_exit_2_and_speak_flags(
        tmp_path: Path, cube_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demos.json"
    signal_bag(tmp_path / "combined.mcap",
               [{**ARM, FINGERS[0]: v, FINGERS[1]: v} for v in grasp(noise=0.0003)])
    code, err = run(import_args(tmp_path / "combined.mcap", out, cube_file), capsys)
    assert code == 2 and "--gripper-joint" in err and "gripper_joints" not in err
    code, err = run(import_args(tmp_path / "combined.mcap", out, cube_file,
                                f"--gripper-joint={FINGERS[0]}", f"--gripper-joint={FINGERS[1]}",
                                "--gripper-threshold", "0.08"), capsys)
    assert code == 2 and "changes implausibly often" in err and "--gripper-min-duration" in err
    assert "--gripper-threshold" in err and "gripper_threshold" not in err and not out.exists()
    code, err = run(import_args(tmp_path / "combined.mcap", out, cube_file,
                                "--gripper-threshold", "0.01,x"), capsys)
    assert code == 2 and "--gripper-threshold '0.01,x'" in err
    code, err = run(import_args(tmp_path / "combined.mcap", out, cube_file,
                                f"--gripper-joint={FINGERS[0]}", f"--gripper-joint={FINGERS[1]}"),
                    capsys)
    assert code == 0 and "kfsem: note: bag '" in err and "levels inferred" in err
    assert "(set them with --gripper-threshold)" in err
    document = json.loads(out.read_text(encoding="utf-8"))
    assert [k["gripper"] for k in document["demonstrations"][0]["keyframes"]] == [
        "open", "closed", "open", "open"]


def test_kfsem_import_bag_help_shows_every_gripper_default(
        capsys: pytest.CaptureFixture[str]) -> None:
    from kfsem_csp.cli import main

    with pytest.raises(SystemExit):
        main(["import-bag", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "default: inferred from the signal's open and closed plateaus" in text
    assert "(default 0.2 s)" in text and "default: the JointState's only joint" in text
    assert "(default: smaller is)" in text

