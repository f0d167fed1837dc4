"""The kfsem command line: in-process through main(argv), plus a few real subprocesses.

The subprocess tests are the ones only a process can show: the installed console
script, exit codes of a real run, closing a pipe early, progress on a terminal.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from builders import cube, cylinder
from builders import scene as scene_document
from model_compare import differences

from kfsem_csp import cli, enumerate_groupings, explain, load_model, load_scene, solve
from kfsem_csp.cli import main
from kfsem_csp.reproduce import solving

ROOT = Path(__file__).resolve().parent.parent
STACKING = str(ROOT / "models" / "stacking.json")
DEMOS = str(ROOT / "instances" / "stacking" / "demonstrations.json")


def scene(task, name):
    return str(ROOT / "instances" / task / "scenes" / f"{name}.json")


def red_pairs_scene(folder, pairs):
    """A scene file of ``pairs`` red cubes and red cylinders: pairs**2 groupings."""
    objects = []
    for i in range(pairs):
        objects.append(cube(f"O{2 * i + 1}", "red", x=0.2 * i, y=0.0))
        objects.append(cylinder(f"O{2 * i + 2}", "red", x=0.2 * i, y=0.5))
    path = folder / "big.json"
    path.write_text(json.dumps(scene_document(objects)))
    return path


def run(capsys, *args):
    """main(argv) in this process: (exit code, stdout, stderr)."""
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def kfsem(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "kfsem_csp.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, stdin=subprocess.DEVNULL)


# ---- real processes -------------------------------------------------------------------------

def test_console_script_is_installed_and_has_a_version():
    script = Path(sys.executable).parent / "kfsem"
    result = subprocess.run([str(script), "--help"], capture_output=True, text=True)
    assert result.returncode == 0 and "learn" in result.stdout
    version = subprocess.run([str(script), "--version"], capture_output=True, text=True)
    assert version.returncode == 0 and version.stdout.startswith("kfsem 0.")


@pytest.mark.parametrize("args, code", [
    (("solve", STACKING, scene("stacking", "case2")), 0),
    (("solve", STACKING, scene("stacking", "case1")), 1),
    (("solve", STACKING, "missing.json"), 2),
])
def test_a_real_run_exits_with_the_documented_code(args, code):
    result = kfsem(*args)
    assert result.returncode == code and "Traceback" not in result.stderr


@pytest.mark.parametrize("args", [("demo",), ("solve", STACKING, scene("stacking", "case1"))])
def test_a_reader_closing_the_pipe_early_ends_the_output_quietly(args):
    command = [sys.executable, "-m", "kfsem_csp.cli", *args]
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE) as process:
        process.stdout.readline()
        process.stdout.close()  # what `| head -1` does
        stderr = process.stderr.read().decode()
        process.wait()
    assert "Traceback" not in stderr and "BrokenPipe" not in stderr, stderr
    assert process.returncode in (0, 1)


def test_progress_shows_on_a_terminal_only(tmp_path):
    import pty

    path = red_pairs_scene(tmp_path, 60)
    command = [sys.executable, "-m", "kfsem_csp.cli", "solve", STACKING, str(path), "--all",
               "--json"]
    piped = subprocess.run(command, capture_output=True, text=True)
    assert piped.returncode == 0 and piped.stderr == ""
    assert json.loads(piped.stdout)["count"] == 3600
    leader, follower = pty.openpty()
    with subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=follower) as process:
        os.close(follower)
        seen = b""
        while True:
            try:
                chunk = os.read(leader, 4096)
            except OSError:
                break
            if not chunk:
                break
            seen += chunk
        process.wait()
    os.close(leader)
    assert process.returncode == 0
    assert b"enumerating groupings: 1,000 found" in seen


def test_show_without_matplotlib_says_how_to_install_it(tmp_path):
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "from kfsem_csp.cli import main\n"
            f"sys.exit(main(['show', {STACKING!r}, '-o', 'x.png']))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=tmp_path, env={**os.environ})
    assert result.returncode == 2
    assert "pip install 'kfsem-csp[plot]'" in result.stderr
    assert "Traceback" not in result.stderr


# ---- learn ----------------------------------------------------------------------------------

def test_learn_writes_the_model_and_a_summary(capsys, tmp_path):
    output = tmp_path / "stacking.json"
    code, out, err = run(capsys, "learn", DEMOS, "-o", output)
    assert code == 0, err
    assert "c2 and c3 must have the same color" in out
    assert differences(load_model(output).to_dict(), load_model(STACKING).to_dict()) == []
    assert err == ""  # not a terminal: no progress noise


def test_learn_keeps_an_existing_output_unless_forced(capsys, tmp_path):
    output = tmp_path / "model.json"
    output.write_text("precious")
    code, _, err = run(capsys, "learn", DEMOS, "-o", output)
    assert code == 2 and "exists already; pass --force" in err
    assert output.read_text() == "precious"
    assert run(capsys, "learn", DEMOS, "-o", output, "--force")[0] == 0
    assert load_model(output).groups == ["c1", "c2", "c3"]


def test_learn_refuses_to_write_over_its_input(capsys, tmp_path):
    demos = tmp_path / "d.json"
    demos.write_bytes(Path(DEMOS).read_bytes())
    code, _, err = run(capsys, "learn", demos, "-o", demos, "--force")
    assert code == 2 and "is also an input" in err
    assert demos.read_bytes() == Path(DEMOS).read_bytes()


def test_learn_takes_settings_inline_or_from_a_file(capsys, tmp_path):
    figure2 = ROOT / "instances/figure2/demonstrations.json"
    inline = tmp_path / "inline.json"
    assert run(capsys, "learn", figure2, "-o", inline, "--config",
               '{"range_rule": "min_max"}')[0] == 0
    size = load_model(inline).group("c2").domain("size")
    assert (size.low, size.high) == pytest.approx((0.02, 0.04))
    settings = tmp_path / "settings.json"
    settings.write_text('{"range_rule": "min_max"}')
    from_file = tmp_path / "from_file.json"
    assert run(capsys, "learn", figure2, "-o", from_file, "--config", settings)[0] == 0
    assert load_model(from_file) == load_model(inline)
    code, _, err = run(capsys, "learn", figure2, "-o", tmp_path / "bad.json", "--config",
                       '{"rangerule": "min_max"}')
    assert code == 2 and "unknown learning setting(s) ['rangerule']" in err
    code, _, err = run(capsys, "learn", figure2, "-o", tmp_path / "bad.json", "--config",
                       '{"range_rule": ')
    assert code == 2 and "give a JSON object" in err


# ---- solve ----------------------------------------------------------------------------------

def test_solve_json_matches_the_python_api(capsys):
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "case2"), "--json")
    assert code == 0
    expected = solve(load_model(STACKING), load_scene(scene("stacking", "case2"))).to_dict()
    assert json.loads(out) == json.loads(json.dumps(expected))


def test_solve_all_json_says_status_completeness_count_and_groupings(capsys):
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "two_pairs"), "--all", "--json")
    document = json.loads(out)
    groupings = enumerate_groupings(load_model(STACKING), load_scene(scene("stacking", "two_pairs")))
    assert code == 0
    assert document == json.loads(json.dumps({**groupings.to_dict(), "explanation": None}))
    assert (document["status"], document["complete"], document["count"]) == ("feasible", True, 2)
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "two_pairs"), "--limit", "1",
                       "--json")
    limited = json.loads(out)
    assert code == 0 and (limited["count"], limited["complete"]) == (1, False)
    assert limited["groupings"] == document["groupings"][:1]


def test_solve_all_json_on_an_infeasible_scene_carries_the_explanation(capsys):
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "case1"), "--all", "--json")
    document = json.loads(out)
    assert code == 1
    assert (document["status"], document["complete"], document["count"]) == ("infeasible", True, 0)
    expected = explain(load_model(STACKING), load_scene(scene("stacking", "case1"))).to_dict()
    assert document["explanation"] == json.loads(json.dumps(expected))


def test_a_limit_says_when_more_groupings_exist(capsys):
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "two_pairs"), "--limit", "1")
    assert code == 0 and "the first 1 grouping(s); more exist" in out
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "two_pairs"), "--limit", "2")
    assert code == 0 and ": 2 grouping(s)" in out and "more exist" not in out


def test_solve_prints_objects_with_attributes_and_targets(capsys):
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "case2"))
    assert code == 0
    assert "c2 grasp" in out and "color: yellow" in out
    assert "c2: close at (" in out and "c3: open  at (" in out


def test_no_grouping_exits_1_with_the_explanation(capsys):
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "case1"))
    assert code == 1
    assert "c2 and c3 must have the same color" in out and "closest candidates" in out


def test_a_time_limit_reached_first_exits_3_never_1(capsys, tmp_path):
    path = red_pairs_scene(tmp_path, 300)
    code, out, _ = run(capsys, "solve", STACKING, path, "--time-limit", "0.000001", "--json")
    assert code == 3
    assert json.loads(out)["status"] == "unknown" and json.loads(out)["feasible"] is False
    code, out, _ = run(capsys, "solve", STACKING, path, "--all", "--time-limit", "0.000001",
                       "--json")
    assert code == 3 and json.loads(out)["complete"] is False


# ---- explain --------------------------------------------------------------------------------

def test_explain_json_has_a_status_either_way(capsys):
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case1"), "--json")
    assert code == 1
    expected = explain(load_model(STACKING), load_scene(scene("stacking", "case1"))).to_dict()
    assert json.loads(out) == json.loads(json.dumps(expected))
    assert json.loads(out)["status"] == "infeasible" and json.loads(out)["minimal"] is True
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case2"), "--json")
    assert code == 0 and json.loads(out)["status"] == "feasible"


# ---- bad input and usage --------------------------------------------------------------------

@pytest.mark.parametrize("args, message", [
    (("solve", STACKING, "missing.json"), "does not exist"),
    (("solve", "missing-model.json", scene("stacking", "case1")), "missing-model.json"),
    (("solve", scene("stacking", "case1"), STACKING), "the model comes first"),
    (("explain", scene("stacking", "case1"), STACKING), "kfsem explain MODEL SCENE"),
    (("learn", ROOT / "instances/stacking/scenes/case1.json", "-o", "x.json"),
     "format is 'kfsem.scene/1'"),
    (("show", STACKING, "-o", "picture.gif"), "ending in .png or .svg"),
])
def test_bad_input_exits_2_with_a_message(capsys, monkeypatch, tmp_path, args, message):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *args)
    assert code == 2 and message in err, err
    assert "Traceback" not in err and out == ""


@pytest.mark.parametrize("args, message", [
    (("solve", STACKING, scene("stacking", "case1"), "--limit", "0"), "'0' is not a positive"),
    (("solve", STACKING, scene("stacking", "case1"), "--limit", "x"), "'x' is not a positive"),
    (("solve", STACKING, scene("stacking", "case1"), "--time-limit", "-1"), "positive number"),
    (("solve", STACKING), "usage"),
    (("frobnicate",), "usage"),
])
def test_usage_errors_exit_2(capsys, args, message):
    with pytest.raises(SystemExit) as stopped:
        main([str(a) for a in args])
    assert stopped.value.code == 2 and message in capsys.readouterr().err


def test_an_internal_error_exits_4_in_one_line(capsys, monkeypatch):
    def broken(*args, **kwargs):
        raise TypeError("something deep")

    monkeypatch.setattr(solving, "solve", broken)
    code, out, err = run(capsys, "solve", STACKING, scene("stacking", "case2"))
    assert code == 4 and out == ""
    assert err.count("\n") == 1 and "internal error (TypeError: something deep)" in err
    assert "please report it" in err


# ---- demo and show --------------------------------------------------------------------------

def test_demo_reports_every_bundled_scene(capsys):
    code, out, err = run(capsys, "demo")
    assert code == 0, err
    scenes = sorted(ROOT.glob("instances/*/scenes/*.json"))
    assert len(scenes) == 12
    for path in scenes:
        assert f"-- {path.parent.parent.name}/{path.stem}: " in out
    assert "-- stacking/two_pairs: 2 grouping(s)" in out
    assert "-- stacking/case1: 0 grouping(s)" in out
    assert "-- serving/banana_on_plate: 0 grouping(s)" in out
    assert "sphere" in out.split("-- serving/banana_on_plate")[1].split("--")[0]


def test_the_demo_finds_the_instances_shipped_in_an_installed_package(tmp_path, monkeypatch):
    installed = tmp_path / "site-packages" / "kfsem_csp"
    (installed / "instances").mkdir(parents=True)
    monkeypatch.setattr(cli, "__file__", str(installed / "cli.py"))
    assert cli.bundled_instances() == installed / "instances"
    monkeypatch.undo()
    assert cli.bundled_instances() == ROOT / "instances"


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG"), (".svg", b"<?xml")])
def test_show_draws_the_model_and_a_scene(capsys, tmp_path, suffix, magic):
    pytest.importorskip("matplotlib")
    output = tmp_path / f"picture{suffix}"
    code, _, err = run(capsys, "show", STACKING, "--scene", scene("stacking", "case1"), "-o", output)
    assert code == 0, err
    assert output.read_bytes().startswith(magic)
    code, _, err = run(capsys, "show", STACKING, "-o", output)
    assert code == 2 and "--force" in err
    code, _, err = run(capsys, "show", STACKING, "-o", STACKING, "--force")
    assert code == 2 and "is also an input" in err


def test_a_dash_reads_the_scene_or_the_model_from_standard_input(capsys, monkeypatch):
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO(Path(scene("stacking", "case2")).read_text()))
    code, out, _ = run(capsys, "solve", STACKING, "-", "--json")
    assert code == 0 and json.loads(out)["assignment"] == {"c2": "O1", "c3": "O4"}
    monkeypatch.setattr("sys.stdin", io.StringIO(Path(STACKING).read_text()))
    assert run(capsys, "solve", "-", scene("stacking", "case2"))[0] == 0
    monkeypatch.setattr("sys.stdin", io.StringIO("{not json"))
    code, _, err = run(capsys, "solve", STACKING, "-")
    assert code == 2 and "file '<stdin>' is not valid JSON" in err
    monkeypatch.setattr("sys.stdin", io.StringIO('{"format": "kfsem.scene/1", "format": 1}'))
    code, _, err = run(capsys, "solve", STACKING, "-")
    assert code == 2 and "has the key 'format' twice" in err  # as strict as a file
    code, _, err = run(capsys, "solve", "-", "-")
    assert code == 2 and "only one of MODEL and SCENE" in err


def test_a_picture_that_cannot_be_written_leaves_the_old_file(capsys, tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    output = tmp_path / "picture.png"
    output.write_bytes(b"old picture")

    def failing_replace(source, target):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", failing_replace)
    code, _, err = run(capsys, "show", STACKING, "-o", output, "--force")
    assert code == 2 and "No space left on device" in err
    assert output.read_bytes() == b"old picture"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["picture.png"]
