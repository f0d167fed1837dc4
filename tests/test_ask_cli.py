"""kfsem ask (the teacher answers in the terminal or from a file) and solve --plausibility."""

from __future__ import annotations

import io
import json

import pytest
from builders import red_cube_document, scene, toy

import kfsem_csp as kf
from kfsem_csp.cli import main


@pytest.fixture
def files(tmp_path):
    demos = tmp_path / "demos.json"
    demos.write_text(json.dumps(red_cube_document()))
    model = tmp_path / "model.json"
    kf.save_model(kf.learn(kf.load_demonstrations(demos)), model)
    blue = tmp_path / "blue.json"
    blue.write_text(json.dumps(scene([
        toy("X", 0.4, -0.2, color="blue", shape="cube", size=0.04),
        toy("R", 0.3, -0.3, color="red", shape="cube", size=0.04),
        toy("Y", 0.6, 0.2, color="green", shape="cylinder", size=0.03)])))
    return demos, model, blue


def run(capsys, *args):
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_the_teacher_answers_in_the_terminal_and_the_refined_model_is_written(
        files, tmp_path, capsys, monkeypatch):
    demos, model, blue = files
    before = model.read_bytes()
    monkeypatch.setattr("sys.stdin", io.StringIO("maybe\nn\n"))
    out = tmp_path / "refined.json"
    code, text, _ = run(capsys, "ask", model, "--demonstrations", demos, "-o", out)
    assert code == 0
    assert "[1] Must c2 have color 'red'" in text
    assert "please answer y, n, s or q" in text  # "maybe" is asked again
    assert "1 answered (0 kept, 1 dropped)" in text
    refined = kf.load_model(out)
    assert refined.answers[0]["about"] == "unary:c2:color"
    assert model.read_bytes() == before  # the input is never modified
    chosen = {g.assignment["c2"] for g in kf.enumerate_groupings(refined, kf.load_scene(blue))}
    assert chosen == {"X", "R"}  # a blue cube too, now that its colour was chance


def test_skip_leaves_a_question_open_and_the_end_of_input_stops(files, tmp_path, capsys,
                                                                monkeypatch):
    demos, model, _ = files
    monkeypatch.setattr("sys.stdin", io.StringIO("s\n"))
    out = tmp_path / "skipped.json"
    code, text, _ = run(capsys, "ask", model, "--demonstrations", demos, "-o", out)
    assert code == 0 and "0 answered (0 kept, 0 dropped), 1 skipped" in text
    assert "unary:c2:color" in kf.load_model(out).doubtful


def test_answers_from_a_file_for_scripts(files, tmp_path, capsys):
    _, model, _ = files
    answers = tmp_path / "answers.json"
    answers.write_text(json.dumps({"unary:c2:color": "yes"}))
    out = tmp_path / "answered.json"
    code, text, _ = run(capsys, "ask", model, "--answers", answers, "-o", out)
    assert code == 0 and "1 answered (1 kept, 0 dropped)" in text
    assert kf.load_model(out).answers[0]["kept"] is True


def test_an_answers_file_naming_no_doubt_is_refused(files, tmp_path, capsys):
    _, model, _ = files
    answers = tmp_path / "answers.json"
    answers.write_text(json.dumps({"unary:c2:weight": "yes"}))
    code, _, err = run(capsys, "ask", model, "--answers", answers, "-o", tmp_path / "o.json")
    assert code == 2 and "no open question about 'unary:c2:weight'" in err
    answers.write_text(json.dumps({"unary:c2:color": "perhaps"}))
    code, _, err = run(capsys, "ask", model, "--answers", answers, "-o", tmp_path / "o.json")
    assert code == 2 and "give \"yes\" or \"no\"" in err


def test_a_scene_question_answered_yes_drops_the_doubt(files, tmp_path, capsys, monkeypatch):
    _, model, blue = files
    monkeypatch.setattr("sys.stdin", io.StringIO("y\nq\n"))
    out = tmp_path / "scene.json"
    code, text, _ = run(capsys, "ask", model, "--scene", blue, "-o", out)
    assert code == 0 and "Would this grouping also do: c2 -> X, c3 -> Y?" in text
    assert kf.load_model(out).answers[0]["kept"] is False


def test_solve_with_plausibility_lists_what_only_some_readings_accept(files, capsys):
    _, model, blue = files
    code, text, _ = run(capsys, "solve", model, blue, "--plausibility")
    assert code == 0
    assert "plausibility: all" in text and "readings of the demonstrations accept this" in text
    assert "groupings only some readings of the demonstrations accept:" in text
    code, text, _ = run(capsys, "solve", model, blue, "--plausibility", "--json")
    document = json.loads(text)
    assert document["assignment"]["c2"] == "R"
    assert document["plausibility"]["share"] == 1.0
    assert any(a["assignment"]["c2"] == "X" and "unary:c2:color" in a["plausibility"]["needs"]
               for a in document["alternatives"])


def test_plausibility_with_a_list_of_groupings_is_a_usage_error(files, capsys):
    _, model, blue = files
    with pytest.raises(SystemExit) as stopped:
        main(["solve", str(model), str(blue), "--plausibility", "--all"])
    assert stopped.value.code == 2
    assert "--plausibility" in capsys.readouterr().err


def test_a_grouping_two_doubtful_groups_refuse_only_together_is_an_alternative(tmp_path, capsys):
    # serving's c5 and c6 both doubtful: on scene1 one grouping needs no doubt dropped, yet
    # the readings that keep both groups refuse it (their objects cannot agree in colour)
    document = kf.load_model("models/serving.json").to_dict()
    document["graph"]["doubtful"].append({"about": "c6", "chance": 0.5})
    model = tmp_path / "serving.json"
    kf.save_model(kf.model_from_dict(document), model)
    code, text, _ = run(capsys, "solve", model, "instances/serving/scenes/scene1.json",
                        "--plausibility", "--json")
    assert code == 0
    alternatives = json.loads(text)["alternatives"]
    joint = [a for a in alternatives if a["plausibility"]["together"] == [["c5", "c6"]]]
    assert joint and not joint[0]["plausibility"]["needs"]
    assert all(a["plausibility"]["share"] < 1 for a in alternatives)
