"""Hostile inputs, issue 24 item 5.

Item 5: no input is read past a byte limit (``KFSEM_MAX_INPUT_BYTES``), whether it is a
file, a device, a FIFO or standard input.
"""

from __future__ import annotations

import io
import os
import threading
from pathlib import Path

import pytest

import kfsem_csp as kf
from kfsem_csp import InputFormatError, KfsemError, ModelFileError
from kfsem_csp.cli import main
from kfsem_csp.io import json_text

ROOT = Path(__file__).resolve().parent.parent
STACKING = ROOT / "models" / "stacking.json"
SCENE = ROOT / "instances" / "stacking" / "scenes" / "two_pairs.json"
DEMOS = ROOT / "instances" / "stacking" / "demonstrations.json"

def run(capsys, *args) -> tuple[int, str]:
    """main(argv) in this process: (exit code, stderr)."""
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err


# ---------------------------------------------------------------- CLI readers

CLI_PATHS = ("validate", "solve_scene", "learn_demonstrations", "learn_config",
             "import_bag_sidecar", "import_bag_per_bag_sidecars", "import_bag_schema")


def cli_cases(path: Path, tmp_path: Path) -> dict[str, list]:
    """Every CLI path that reads a JSON or YAML file, with ``path`` as that file."""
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
    assert refused.value.kind == "size" and stream.given == 1001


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
