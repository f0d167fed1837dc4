"""Hostile inputs, issue 24 items 4, 5 and the NaN gripper of item 11.

Item 4: YAML that stands for a huge or endless document (an alias bomb, an alias cycle,
nesting thousands deep, an integer too long to convert), and JSON nested 100,000 deep, is
refused with a KfsemError naming the line, by every loader that reads YAML: scenes,
demonstrations, sidecars, ``--config``, ``--schema`` and batch folders; exit 2 on the CLI.
Item 5: no input is read past a byte limit (``KFSEM_MAX_INPUT_BYTES``), whether it is a
file, a device, a FIFO or standard input. Item 11: a NaN or infinite gripper position in a
bag is refused, not read as "open".
"""

from __future__ import annotations

import io
import json
import math
import os
import threading
from pathlib import Path

import pytest

import kfsem_csp as kf
from kfsem_csp import InputFormatError, KfsemError, ModelFileError
from kfsem_csp.cli import main
from kfsem_csp.io import json_text, yaml_text

ROOT = Path(__file__).resolve().parent.parent
STACKING = ROOT / "models" / "stacking.json"
SCENE = ROOT / "instances" / "stacking" / "scenes" / "two_pairs.json"
DEMOS = ROOT / "instances" / "stacking" / "demonstrations.json"

def run(capsys, *args) -> tuple[int, str]:
    """main(argv) in this process: (exit code, stderr)."""
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err


# ---------------------------------------------------------------- hostile YAML texts

def alias_bomb(lines: int = 7) -> str:
    """The issue's bomb: each line a list of nine aliases of the line before."""
    names = "abcdefghij"
    rows = ["- &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    rows += [f"- &{names[i]} [" + ", ".join([f"*{names[i - 1]}"] * 9) + "]"
             for i in range(1, lines)]
    return "\n".join(rows) + "\n"


HOSTILE_YAML = {
    # name: (text, what the refusal says, its line)
    "alias_bomb": (alias_bomb(), "up to the alias *e, aliases repeat 141,148 nodes", 6),
    "alias_cycle": ("&a [*a]\n", "the alias *a is inside the node &a", 1),
    # the 100th list (line 101) is the 101st level under the mapping; one bracket a line
    # keeps ruamel's scanner fast (see the one-line case below)
    "deep_nesting": ("x: 1\ny: " + "[\n" * 5000 + "]\n" * 5000, "it nests more than 100 levels",
                     101),
    "long_integer": ("format: kfsem.scene/1\nobjects: []\nn: " + "7" * 5000 + "\n",
                     "an integer of 5,000 digits", 3),
}


@pytest.fixture(params=sorted(HOSTILE_YAML))
def hostile_yaml(request, tmp_path) -> tuple[Path, str]:
    """A hostile .yaml file and the pattern its refusal matches (with its line)."""
    pytest.importorskip("ruamel.yaml")
    text, what, line = HOSTILE_YAML[request.param]
    path = tmp_path / f"{request.param}.yaml"
    path.write_text(text, encoding="utf-8")
    return path, f"refused at line {line} of the YAML: {what}"


def test_hostile_yaml_is_refused_with_its_line_by_load_scene(hostile_yaml):
    path, message = hostile_yaml
    with pytest.raises(InputFormatError, match=message.replace("*", r"\*")):
        kf.load_scene(path)


def test_hostile_yaml_is_refused_with_its_line_by_load_demonstrations(hostile_yaml):
    path, message = hostile_yaml
    with pytest.raises(InputFormatError, match=message.replace("*", r"\*")):
        kf.load_demonstrations(path)


CLI_PATHS = ("validate", "solve_scene", "learn_demonstrations", "learn_config",
             "import_bag_sidecar", "import_bag_per_bag_sidecars", "import_bag_schema")


def cli_cases(path: Path, tmp_path: Path) -> dict[str, list]:
    """Every CLI path that reads a YAML file, with ``path`` as that file."""
    sidecar = tmp_path / "sidecar.json"
    sidecar.write_text('{"O1": {"attributes": {"color": "red"}}}', encoding="utf-8")
    bag = tmp_path / "never-read.mcap"  # refused before the bag is opened
    return {
        "validate": ["validate", path],
        "solve_scene": ["solve", STACKING, path],
        "learn_demonstrations": ["learn", path, "-o", tmp_path / "m.json"],
        "learn_config": ["learn", DEMOS, "-o", tmp_path / "m.json", "--config", path],
        "import_bag_sidecar": ["import-bag", bag, "-o", tmp_path / "d.json", "--scene",
                               "--base-frame", "world", "--attributes", path],
        "import_bag_per_bag_sidecars": ["import-bag", bag, "-o", tmp_path / "d.json",
                                        "--base-frame", "world", "--bag-attributes", path,
                                        "--schema", "color=discrete", "--gripper-topic", "/g"],
        "import_bag_schema": ["import-bag", bag, "-o", tmp_path / "d.json", "--base-frame",
                              "world", "--attributes", sidecar, "--schema", path,
                              "--gripper-topic", "/g"],
    }


@pytest.mark.parametrize("command", CLI_PATHS)
def test_hostile_yaml_exits_2_with_its_line_on_every_cli_path(capsys, tmp_path, hostile_yaml,
                                                              command):
    path, message = hostile_yaml
    code, err = run(capsys, *cli_cases(path, tmp_path)[command])
    assert code == 2, err
    assert message in err and "internal error" not in err


def test_hostile_yaml_scene_in_a_batch_folder_is_an_error_record(capsys, tmp_path,
                                                                 hostile_yaml):
    path, message = hostile_yaml
    folder = tmp_path / "scenes"
    folder.mkdir()
    path.rename(folder / "hostile.yaml")
    (folder / "fine.json").write_bytes(SCENE.read_bytes())
    output = tmp_path / "out.jsonl"
    code, err = run(capsys, "batch", STACKING, "--scenes", folder, "-o", output, "--jobs", "1")
    assert code == 2 and "internal error" not in err
    records = {Path(r["scene"]).name: r for r in map(json.loads, output.read_text().splitlines())}
    assert records["fine.json"]["status"] == "feasible"
    assert records["hostile.yaml"]["status"] == "error"
    assert message in records["hostile.yaml"]["error"]


# ---------------------------------------------------------------- what is not refused

def identity_scene(n: int) -> str:
    """A scene whose first object names its orientation and every other one repeats it."""
    rows = ["format: kfsem.scene/1", "objects:"]
    for i in range(n):
        orientation = "&identity {x: 0, y: 0, z: 0, w: 1}" if i == 0 else "*identity"
        rows += [f"  - id: O{i}",
                 f"    pose: {{position: {{x: {i}, y: 0, z: 0}}, orientation: {orientation}}}"]
    return "\n".join(rows) + "\n"


def test_aliases_that_repeat_less_than_the_file_writes_are_read(tmp_path, monkeypatch):
    pytest.importorskip("ruamel.yaml")
    path = tmp_path / "scene.yaml"
    path.write_text(identity_scene(300), encoding="utf-8")
    # 299 aliases repeat 9 nodes each, fewer than the file writes out: read even with no
    # allowance beyond that
    monkeypatch.setattr(yaml_text, "ALIAS_ALLOWANCE", 0)
    scene = kf.load_scene(path)
    assert scene.n_objects == 300 and (scene.orientations[:, 3] == 1).all()


def test_an_alias_bomb_is_refused_at_the_first_alias_past_the_allowance(tmp_path,
                                                                        monkeypatch):
    pytest.importorskip("ruamel.yaml")
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb(), encoding="utf-8")
    # lines 2 and 3 repeat 9 x 10 = 90 and 9 x 91 = 819 nodes; line 4's first alias adds
    # 820: 1,729 passes 1,000 plus the 12 nodes written out so far, and 909 did not
    monkeypatch.setattr(yaml_text, "ALIAS_ALLOWANCE", 1000)
    with pytest.raises(InputFormatError, match=r"line 4 of the YAML: up to the alias \*c, "
                                               r"aliases repeat 1,729 nodes but the file "
                                               r"writes out only 12"):
        kf.load_scene(path)


def test_aliases_nesting_deeper_than_the_limit_are_refused(tmp_path):
    pytest.importorskip("ruamel.yaml")
    rows = ["a0: &a0 [x]"] + [f"a{i}: &a{i} [*a{i - 1}]" for i in range(1, 150)]
    path = tmp_path / "chain.yaml"
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    # line k nests k lists and a scalar under the document's mapping, k + 2 levels: line 99
    # is the first past the limit
    line = yaml_text.MAX_YAML_DEPTH - 1
    with pytest.raises(InputFormatError, match=f"line {line} of the YAML: it nests more than"):
        kf.load_scene(path)


def test_5000_deep_nesting_on_one_line_is_refused(tmp_path):
    pytest.importorskip("ruamel.yaml")
    path = tmp_path / "scene.yaml"
    path.write_text("[" * 5000 + "]" * 5000 + "\n", encoding="utf-8")
    with pytest.raises(InputFormatError, match="line 1 of the YAML: it nests more than 100"):
        kf.load_scene(path)


def test_a_mapping_that_contains_its_own_alias_is_a_cycle(tmp_path):
    pytest.importorskip("ruamel.yaml")
    path = tmp_path / "scene.yaml"
    path.write_text("format: kfsem.scene/1\nobjects: &o\n  - id: O1\n    pose: *o\n",
                    encoding="utf-8")
    with pytest.raises(InputFormatError, match=r"line 4 of the YAML: the alias \*o is inside"):
        kf.load_scene(path)


def test_an_undefined_alias_still_names_its_line(tmp_path):
    pytest.importorskip("ruamel.yaml")
    path = tmp_path / "scene.yaml"
    path.write_text("format: kfsem.scene/1\nobjects: *nothing\n", encoding="utf-8")
    with pytest.raises(InputFormatError, match="at line 2, column 10: found undefined alias"):
        kf.load_scene(path)


# ---------------------------------------------------------------- hostile JSON

def test_json_nested_100000_deep_names_the_depth_and_place(tmp_path, capsys):
    path = tmp_path / "scene.json"
    path.write_text('{"format": "kfsem.scene/1",\n "objects": ' + "[" * 100_000
                    + "]" * 100_000 + "}", encoding="utf-8")
    with pytest.raises(InputFormatError, match="too deeply to read "
                                               r"\(100,001 levels at line 2, column 100012\)"):
        kf.load_scene(path)
    with pytest.raises(ModelFileError, match="100,001 levels at line 2, column 100012"):
        kf.load_model(path)
    code, err = run(capsys, "solve", STACKING, path)
    assert code == 2 and "too deeply" in err


def test_json_integer_of_5000_digits_exits_2_with_its_place(tmp_path, capsys):
    path = tmp_path / "scene.json"
    path.write_text('{"format": "kfsem.scene/1",\n "n": ' + "7" * 5000 + "}", encoding="utf-8")
    code, err = run(capsys, "validate", path)
    assert code == 2 and "too many digits at line 2, column 7" in err


# ---------------------------------------------------------------- input size (item 5)

class Endless(io.RawIOBase):
    """A stream of zeros that never ends, counting what was read from it."""

    def __init__(self) -> None:
        self.given = 0

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        buffer[:] = b"0" * len(buffer)
        self.given += len(buffer)
        return len(buffer)

    def readall(self) -> bytes:
        raise AssertionError("an endless stream must not be read to its end")


def test_an_endless_stream_is_read_one_byte_past_the_limit_only(monkeypatch):
    monkeypatch.setenv("KFSEM_MAX_INPUT_BYTES", "1000")
    stream = Endless()
    with pytest.raises(json_text.JsonTextProblem) as refused:
        json_text.read_input(stream)
    assert refused.value.reason == "size" and stream.given == 1001


def test_dev_zero_is_refused_by_validate_and_solve(capsys, monkeypatch):
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero here")
    monkeypatch.setenv("KFSEM_MAX_INPUT_BYTES", str(2**20))
    for command in (["validate", "/dev/zero"], ["solve", STACKING, "/dev/zero"],
                    ["solve", "/dev/zero", SCENE]):
        code, err = run(capsys, *command)
        assert code == 2 and "larger than 1,048,576 bytes" in err, (command, err)
        assert "KFSEM_MAX_INPUT_BYTES" in err


def test_endless_standard_input_is_refused(capsys, monkeypatch):
    monkeypatch.setenv("KFSEM_MAX_INPUT_BYTES", "5000")
    stream = Endless()
    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BufferedReader(stream)))
    code, err = run(capsys, "solve", "-", SCENE)
    assert code == 2 and "standard input is larger than 5,000 bytes" in err
    assert stream.given < 5000 + 2 * io.DEFAULT_BUFFER_SIZE  # the buffer reads ahead a little


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_an_endless_fifo_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("KFSEM_MAX_INPUT_BYTES", "100000")
    fifo = tmp_path / "scene.json"
    os.mkfifo(fifo)

    def write_forever() -> None:
        with open(fifo, "wb") as pipe, pytest.raises(BrokenPipeError):
            while True:
                pipe.write(b" " * 65536)

    writer = threading.Thread(target=write_forever, daemon=True)
    writer.start()
    with pytest.raises(InputFormatError, match="larger than 100,000 bytes"):
        kf.load_scene(fifo)
    writer.join(timeout=30)
    assert not writer.is_alive()


def test_a_file_of_exactly_the_limit_is_read_one_byte_more_is_refused(tmp_path, monkeypatch):
    text = SCENE.read_text(encoding="utf-8")
    monkeypatch.setenv("KFSEM_MAX_INPUT_BYTES", str(len(text.encode()) + 10))
    path = tmp_path / "scene.json"
    path.write_text(text + " " * 10, encoding="utf-8")
    assert kf.load_scene(path).n_objects == kf.load_scene(SCENE).n_objects
    path.write_text(text + " " * 11, encoding="utf-8")
    with pytest.raises(InputFormatError, match=f"larger than {len(text) + 10:,} bytes"):
        kf.load_scene(path)


def test_a_sparse_file_past_the_limit_is_refused_without_reading_it(tmp_path):
    path = tmp_path / "huge.json"
    with open(path, "wb") as sparse:
        sparse.truncate(json_text.MAX_INPUT_BYTES + 1)  # no blocks: reading it would be slow
    with pytest.raises(InputFormatError, match="larger than 134,217,728 bytes"):
        kf.load_demonstrations(path)
    with pytest.raises(ModelFileError, match="larger than 134,217,728 bytes"):
        kf.load_model(path)


def test_every_cli_file_reader_keeps_the_limit(capsys, tmp_path, monkeypatch):
    pytest.importorskip("ruamel.yaml")
    big = tmp_path / "big.yaml"
    big.write_text("# " + "x" * 2000 + "\n{}\n", encoding="utf-8")
    monkeypatch.setenv("KFSEM_MAX_INPUT_BYTES", "1000")
    for name, command in cli_cases(big, tmp_path).items():
        code, err = run(capsys, *command)
        assert code == 2 and "larger than 1,000 bytes" in err, (name, err)


@pytest.mark.parametrize("setting", ["lots", "0", "-5", ""])
def test_a_bad_limit_in_the_environment_is_named(capsys, monkeypatch, setting):
    monkeypatch.setenv("KFSEM_MAX_INPUT_BYTES", setting)
    with pytest.raises(KfsemError, match="KFSEM_MAX_INPUT_BYTES is"):
        kf.load_scene(SCENE)
    code, err = run(capsys, "solve", STACKING, SCENE)
    assert code == 2 and "set it to a positive whole number of bytes" in err


# ---------------------------------------------------------------- NaN gripper (item 11)

@pytest.mark.parametrize("position", [math.nan, math.inf, -math.inf])
def test_nan_or_infinite_gripper_position_in_a_bag_is_refused(tmp_path, position):
    pytest.importorskip("rosbags")
    from test_bags import CHAIN, SECOND, BagWriter, pose

    from kfsem_csp.io.bags import demonstration_from_bag

    path = tmp_path / "nan"
    with BagWriter(path, "mcap") as bag:
        for k in range(3):
            bag.tf(k * SECOND, [("world", "tool", pose(0.1 * k, 0.0, 0.5)),
                                ("world", "cube", pose(0.5, 0.5, 0.02))])
            bag.joint(k * SECOND, position if k == 1 else 0.08)
    with pytest.raises(InputFormatError, match=rf"bag '{path}', topic '/gripper': the "
                                               r"JointState at 1\.000 s after the bag's start "
                                               f"has the position {position!r} for joint "
                                               "'finger'"):
        demonstration_from_bag(path, **CHAIN)
