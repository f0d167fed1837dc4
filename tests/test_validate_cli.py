"""``kfsem validate FILE ...``: the library's own loaders check files of any kind.

Every file is checked, in order: a valid one gets a line on standard output, an invalid one
the loader's message (what is wrong where, and how to fix it) on standard error, and the
exit code is 2 when any file is invalid.
"""

import io
import json
from pathlib import Path

import pytest

from kfsem_csp.cli import main

ROOT = Path(__file__).resolve().parent.parent
DEMOS = ROOT / "instances" / "stacking" / "demonstrations.json"
SCENE = ROOT / "instances" / "stacking" / "scenes" / "case2.json"
MODEL = ROOT / "models" / "stacking.json"


def run(capsys, *args):
    """main(argv) in this process: (exit code, stdout, stderr)."""
    code = main(["validate", *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def written(folder, name, document):
    path = folder / name
    path.write_text(document if isinstance(document, str) else json.dumps(document))
    return path


@pytest.mark.parametrize("path, line", [
    (DEMOS, "valid kfsem.demonstrations/1 (3 demonstrations, 13 keyframes, 5 attributes)"),
    (SCENE, "valid kfsem.scene/1 (4 objects)"),
    (MODEL, "valid kfsem.model/1 (3 groups, 12 constraints)"),
])
def test_a_valid_file_of_each_kind_gets_one_line(capsys, path, line):
    assert run(capsys, path) == (0, f"{path}: {line}\n", "")


def test_every_bundled_file_is_valid(capsys):
    files = sorted(ROOT.glob("instances/*/demonstrations.json")) + sorted(
        ROOT.glob("instances/*/scenes/*.json")) + sorted(ROOT.glob("models/*.json"))
    code, out, err = run(capsys, *files)
    assert (code, err) == (0, "")
    assert out.splitlines() == [line for line in out.splitlines() if ": valid kfsem." in line]
    assert len(out.splitlines()) == len(files)


def test_a_singular_count_reads_as_one(capsys, tmp_path):
    scene = json.loads(SCENE.read_text())
    scene["objects"] = scene["objects"][:1]
    path = written(tmp_path, "one.json", scene)
    assert run(capsys, path)[1] == f"{path}: valid kfsem.scene/1 (1 object)\n"


def test_an_invalid_file_gets_the_loaders_message_and_exit_2(capsys, tmp_path):
    demos = json.loads(DEMOS.read_text())
    demos["demonstrations"][1]["keyframes"][2]["gripper"] = "half"
    path = written(tmp_path, "demos.json", demos)
    code, out, err = run(capsys, path)
    assert (code, out) == (2, "")
    assert err == (f"kfsem: file '{path}', demonstration 'demo 2: blue cube on blue "
                   "cylinder', keyframe 3: gripper is 'half'. Write \"open\" or \"closed\"\n")


def test_a_model_error_names_the_group_and_field(capsys, tmp_path):
    model = json.loads(MODEL.read_text())
    model["nodes"][1]["pose"]["orientation"] = [1.0, 0.0, 0.0]
    code, _, err = run(capsys, written(tmp_path, "model.json", model))
    assert code == 2
    assert "group 'c2', 'pose': 'orientation' is [1.0, 0.0, 0.0], expected an array of 4" in err


def test_a_scene_error_names_the_object(capsys, tmp_path):
    scene = json.loads(SCENE.read_text())
    scene["objects"][2]["extent"]["x"] = -0.04
    code, _, err = run(capsys, written(tmp_path, "scene.json", scene))
    object_id = scene["objects"][2]["id"]
    assert code == 2 and f"object '{object_id}': extent is [-0.04," in err
    assert "Every extent must be positive" in err


def test_every_file_is_checked_and_the_invalid_ones_counted(capsys, tmp_path):
    bad = written(tmp_path, "bad.json", {"format": "kfsem.scene/1"})
    code, out, err = run(capsys, DEMOS, bad, MODEL, tmp_path / "missing.json")
    assert code == 2
    assert out.splitlines() == [f"{DEMOS}: valid kfsem.demonstrations/1 (3 demonstrations, "
                                "13 keyframes, 5 attributes)",
                                f"{MODEL}: valid kfsem.model/1 (3 groups, 12 constraints)"]
    assert err.splitlines() == [
        f"kfsem: file '{bad}': the file lacks 'objects'. List the scene's objects, or write "
        "\"objects\": [] for an empty scene",
        f"kfsem: file '{tmp_path / 'missing.json'}' does not exist. Check the path.",
        "kfsem: 2 of 4 files are invalid"]


KNOWN = "kfsem validate reads the formats kfsem.demonstrations/1, kfsem.scene/1, kfsem.model/1"


@pytest.mark.parametrize("document, problem", [
    ({"objects": []}, "has no 'format' field"),
    ({"format": "kfsem.robot/2"}, "has the format 'kfsem.robot/2', which this version of "
                                  "kfsem-csp does not read"),
    ({"format": 1}, "has the format 1, which this version of kfsem-csp does not read"),
    ([1, 2], "is [1, 2], not a JSON object, so it is no kfsem file"),
])
def test_a_file_of_no_known_format_is_told_the_known_formats(capsys, tmp_path, document, problem):
    path = written(tmp_path, "x.json", document)
    code, out, err = run(capsys, path)
    assert (code, out) == (2, "")
    assert err == f"kfsem: file '{path}' {problem}. {KNOWN}: give the file's kind in its " \
                  "'format' field\n"


@pytest.mark.parametrize("text, message", [
    ("{not json", "is not valid JSON: Expecting property name enclosed in double quotes at "
                  "line 1, column 2"),
    ('{"format": "kfsem.scene/1", "format": "kfsem.scene/1", "objects": []}',
     "has the key 'format' twice"),
    ("\ufeff{}", "starts with a byte-order mark"),
])
def test_the_text_is_read_as_strictly_as_by_the_loaders(capsys, tmp_path, text, message):
    code, _, err = run(capsys, written(tmp_path, "x.json", text))
    assert code == 2 and message in err


def test_bytes_that_are_not_utf8_are_named(capsys, tmp_path):
    path = tmp_path / "latin1.json"
    path.write_bytes(b'{"format": "kfsem.scene/1", "objects": [], "frame": "caf\xe9"}')
    code, _, err = run(capsys, path)
    assert code == 2 and "is not UTF-8 text: byte 0xe9 at line 1, column 57" in err


def test_a_directory_cannot_be_read(capsys, tmp_path):
    code, _, err = run(capsys, tmp_path)
    assert code == 2 and f"file '{tmp_path}' cannot be read" in err


def test_a_dash_reads_standard_input(capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin", io.StringIO(MODEL.read_text()))
    assert run(capsys, "-") == (0, "<stdin>: valid kfsem.model/1 (3 groups, 12 constraints)\n",
                                "")
    monkeypatch.setattr("sys.stdin", io.StringIO('{"format": "kfsem.scene/1", "objects": 3}'))
    code, out, err = run(capsys, SCENE, "-")
    assert code == 2 and out.startswith(f"{SCENE}: valid")
    assert err.startswith("kfsem: file '<stdin>': objects is not a list but int.")


def test_standard_input_is_read_once(capsys):
    code, out, err = run(capsys, "-", SCENE, "-")
    assert (code, out) == (2, "")
    assert "standard input ('-') can be read only once" in err


def test_standard_input_that_is_not_utf8_is_named(capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(b'{"format": "\xff"}'),
                                                      encoding="utf-8"))
    code, _, err = run(capsys, "-")
    assert code == 2 and "standard input is not UTF-8 text" in err


def test_validate_needs_a_file(capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["validate"])
    assert stopped.value.code == 2
    assert "the following arguments are required: FILE" in capsys.readouterr().err


def test_help_lists_validate(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "validate" in capsys.readouterr().out
