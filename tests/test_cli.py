"""The kfsem command line: in-process through main(argv), plus a few real subprocesses.

The subprocess tests are the ones only a process can show: the installed console
script, exit codes of a real run, closing a pipe early, progress on a terminal. Most are
started before the first test of the session (``start_early``, see conftest.Early), so
that they run on the machine's other core while the in-process tests run.
"""

import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from builders import cube, cylinder
from builders import scene as scene_document
from model_compare import differences

from kfsem_csp import cli, enumerate_groupings, explain, load_model, solve
from kfsem_csp.cli import main

ROOT = Path(__file__).resolve().parent.parent
STACKING = str(ROOT / "models" / "stacking.json")
DEMOS = str(ROOT / "instances" / "stacking" / "demonstrations.json")
KFSEM = [sys.executable, "-m", "kfsem_csp.cli"]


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


# ---- learn ----------------------------------------------------------------------------------

def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["--help"])
    out = capsys.readouterr().out
    assert stopped.value.code == 0
    for command in ("learn", "solve", "explain", "show", "demo"):
        assert command in out


def test_learn_writes_the_model_and_a_summary(capsys, tmp_path, bundled_models):
    output = tmp_path / "stacking.json"
    code, out, err = run(capsys, "learn", DEMOS, "-o", output)
    assert code == 0, err
    assert "c2 and c3 must have the same color" in out
    assert "every constraint is supported by 3 of 3 demonstrations" in out
    assert "to check: c2 and c3 had the same color in every demonstration" in out
    assert differences(load_model(output).to_dict(), bundled_models["stacking"].to_dict()) == []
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
    setting = '{"range_rule": "min_max", "relevance_ratio": null}'  # null: infinite, off
    assert run(capsys, "learn", figure2, "-o", inline, "--config", setting)[0] == 0
    size = load_model(inline).group("c2").domain("size")
    assert (size.low, size.high) == pytest.approx((0.02, 0.04))
    settings = tmp_path / "settings.json"
    settings.write_text(setting)
    from_file = tmp_path / "from_file.json"
    assert run(capsys, "learn", figure2, "-o", from_file, "--config", settings)[0] == 0
    assert load_model(from_file) == load_model(inline)


def test_learn_paper_learns_by_the_papers_rules(capsys, tmp_path):
    import kfsem_csp as kf

    sorting = ROOT / "instances/sorting/demonstrations.json"
    paper, default = tmp_path / "paper.json", tmp_path / "default.json"
    assert run(capsys, "learn", sorting, "-o", paper, "--paper")[0] == 0
    assert run(capsys, "learn", sorting, "-o", default)[0] == 0
    expected = kf.learn(kf.load_demonstrations(sorting), config=kf.LearningConfig.paper())
    assert load_model(paper) == expected and load_model(default) != expected
    with pytest.raises(SystemExit) as stopped:
        run(capsys, "learn", sorting, "-o", tmp_path / "both.json", "--paper", "--config",
            '{"w_max": 0.03}')
    err = capsys.readouterr().err
    assert stopped.value.code == 2 and "--config" in err and "--paper" in err


@pytest.mark.parametrize("setting, in_file, message", [
    ('{"rangerule": "min_max"}', None, "unknown learning setting(s) ['rangerule']"),
    ('{"range_rule": ', None, "give a JSON object"),
    ('{"w_max": -1}', None, "LearningConfig.w_max is -1"),
    ("settings.json", '["min_max"]', "learning settings 'settings.json' must be a JSON object"),
    ("settings.json", "{", "cannot read learning settings 'settings.json'"),
    ("missing.json", None, "cannot read learning settings 'missing.json'"),
])
def test_bad_learning_settings_exit_2(capsys, monkeypatch, tmp_path, setting, in_file, message):
    monkeypatch.chdir(tmp_path)
    if in_file is not None:
        Path(setting).write_text(in_file)
    code, _, err = run(capsys, "learn", DEMOS, "-o", "model.json", "--config", setting)
    assert code == 2 and message in err, err
    assert not (tmp_path / "model.json").exists()


# ---- solve ----------------------------------------------------------------------------------

def test_solve_json_matches_the_python_api(capsys, bundled_models, bundled_scene):
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "case2"), "--json")
    assert code == 0
    expected = solve(bundled_models["stacking"], bundled_scene("stacking", "case2")).to_dict()
    assert json.loads(out) == json.loads(json.dumps(expected))


def test_solve_all_json_says_status_completeness_count_and_groupings(capsys, bundled_models,
                                                                     bundled_scene):
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "two_pairs"), "--all", "--json")
    document = json.loads(out)
    groupings = enumerate_groupings(bundled_models["stacking"], bundled_scene("stacking", "two_pairs"))
    assert code == 0
    assert document == json.loads(json.dumps({**groupings.to_dict(), "explanation": None}))
    assert (document["status"], document["complete"], document["count"]) == ("feasible", True, 2)
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "two_pairs"), "--limit", "1",
                       "--json")
    limited = json.loads(out)
    assert code == 0 and (limited["count"], limited["complete"]) == (1, False)
    assert limited["groupings"] == document["groupings"][:1]


def test_solve_all_json_on_an_infeasible_scene_carries_the_explanation(capsys, bundled_models,
                                                                       bundled_scene):
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "case1"), "--all", "--json")
    document = json.loads(out)
    assert code == 1
    assert (document["status"], document["complete"], document["count"]) == ("infeasible", True, 0)
    expected = explain(bundled_models["stacking"], bundled_scene("stacking", "case1")).to_dict()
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
    assert "c2: closed at (" in out and "c3: open   at (" in out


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

def test_explain_json_has_a_status_either_way(capsys, bundled_models, bundled_scene):
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case1"), "--json")
    assert code == 1
    expected = explain(bundled_models["stacking"], bundled_scene("stacking", "case1")).to_dict()
    assert json.loads(out) == json.loads(json.dumps(expected))
    assert json.loads(out)["status"] == "infeasible" and json.loads(out)["minimal"] is True
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case2"), "--json")
    assert code == 0 and json.loads(out)["status"] == "feasible"


def test_explain_in_words(capsys):
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case1"))
    assert code == 1 and "c2 and c3 must have the same color" in out
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case2"))
    assert code == 0 and "a grouping exists; nothing to explain" in out


# ---- bad input and usage --------------------------------------------------------------------

@pytest.mark.parametrize("args, message", [
    (("solve", STACKING, "missing.json"), "does not exist"),
    (("solve", "missing-model.json", scene("stacking", "case1")), "missing-model.json"),
    (("solve", scene("stacking", "case1"), STACKING), "the model comes first"),
    (("explain", scene("stacking", "case1"), STACKING), "kfsem explain MODEL SCENE"),
    (("learn", ROOT / "instances/stacking/scenes/case1.json", "-o", "x.json"),
     "format is 'kfsem.scene/1'"),
    (("show", STACKING, "-o", "picture.gif"), "ending in .png or .svg"),
    (("demo", "--instances", "."), "no task folders with a demonstrations.json"),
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
    (("solve", STACKING, scene("stacking", "case1"), "--time-limit", "inf"), "positive number"),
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

    monkeypatch.setattr(cli.files, "load_scene", broken)
    code, out, err = run(capsys, "solve", STACKING, scene("stacking", "case2"))
    assert code == 4 and out == ""
    assert err.count("\n") == 1 and "internal error (TypeError: something deep)" in err
    assert "please report it" in err


def test_an_interrupt_exits_130(capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli.files, "load_scene", interrupted)
    code, out, err = run(capsys, "solve", STACKING, scene("stacking", "case2"))
    assert (code, out, err) == (130, "", "kfsem: interrupted\n")


# ---- standard input -------------------------------------------------------------------------

def test_a_dash_reads_the_scene_or_the_model_from_standard_input(capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin", io.StringIO(Path(scene("stacking", "case2")).read_text()))
    code, out, _ = run(capsys, "solve", STACKING, "-", "--json")
    assert code == 0 and json.loads(out)["assignment"] == {"c2": "O1", "c3": "O4"}
    monkeypatch.setattr("sys.stdin", io.StringIO(Path(STACKING).read_text()))
    assert run(capsys, "solve", "-", scene("stacking", "case2"))[0] == 0


@pytest.mark.parametrize("text, message", [
    ("{not json", "file '<stdin>' is not valid JSON"),
    ('{"format": "kfsem.scene/1", "format": 1}', "has the key 'format' twice"),  # as strict as a file
])
def test_standard_input_is_held_to_the_file_rules(capsys, monkeypatch, text, message):
    monkeypatch.setattr("sys.stdin", io.StringIO(text))
    code, _, err = run(capsys, "solve", STACKING, "-")
    assert code == 2 and message in err


def test_only_one_input_can_come_from_standard_input(capsys):
    code, _, err = run(capsys, "solve", "-", "-")
    assert code == 2 and "only one of MODEL and SCENE" in err


def test_learning_from_standard_input(capsys, monkeypatch, tmp_path, bundled_models):
    monkeypatch.setattr("sys.stdin", io.StringIO(Path(DEMOS).read_text()))
    output = tmp_path / "model.json"
    code, out, err = run(capsys, "learn", "-", "-o", output)
    assert code == 0, err
    assert differences(load_model(output).to_dict(), bundled_models["stacking"].to_dict()) == []


def test_standard_input_that_is_not_utf8_is_named(capsys, monkeypatch):
    raw = io.TextIOWrapper(io.BytesIO(b'{"format": "\xff"}'), encoding="utf-8")
    monkeypatch.setattr("sys.stdin", raw)
    code, _, err = run(capsys, "solve", STACKING, "-")
    assert code == 2 and "standard input is not UTF-8 text" in err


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
    monkeypatch.setattr(cli.commands, "__file__", str(installed / "cli" / "commands.py"))
    assert cli.bundled_instances() == installed / "instances"
    monkeypatch.undo()
    # From the work tree (an editable install) they are the repository's; .ci/newest runs
    # the suite against a regular install, whose package ships its own copy.
    here = Path(cli.commands.__file__).resolve().parents[1]
    shipped = ROOT / "instances" if here == ROOT / "src" / "kfsem_csp" else here / "instances"
    assert cli.bundled_instances() == shipped


def test_show_writes_the_picture_and_guards_existing_files(capsys, tmp_path):
    pytest.importorskip("matplotlib")
    output = tmp_path / "picture.png"
    code, out, err = run(capsys, "show", STACKING, "--scene", scene("stacking", "case1"),
                         "-o", output)
    assert code == 0 and out == f"wrote {output}\n", err
    assert output.read_bytes().startswith(b"\x89PNG")
    before = output.read_bytes()
    code, _, err = run(capsys, "show", STACKING, "-o", output)
    assert code == 2 and "--force" in err and output.read_bytes() == before
    code, _, err = run(capsys, "show", STACKING, "-o", STACKING, "--force")
    assert code == 2 and "is also an input" in err
    code, _, err = run(capsys, "show", STACKING, "--scene", output, "-o", output, "--force")
    assert code == 2 and "is also an input" in err and output.read_bytes() == before


def test_show_without_matplotlib_says_how_to_install_it(capsys, monkeypatch, tmp_path):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # `import matplotlib` fails
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "show", STACKING, "-o", "x.png")
    assert code == 2 and out == ""
    assert "pip install 'kfsem-csp[plot]'" in err
    assert "Traceback" not in err and not (tmp_path / "x.png").exists()


# ---- real processes -------------------------------------------------------------------------

REAL_RUNS = {"exit 0": ["solve", STACKING, scene("stacking", "case2")],
             "exit 1": ["solve", STACKING, scene("stacking", "case1")],
             "exit 2": ["solve", STACKING, "missing.json"]}


def start_early(early):
    """This module's real processes, started before the first test (conftest.Early)."""
    early.run("version", [Path(sys.executable).parent / "kfsem", "--version"])
    for name, args in REAL_RUNS.items():
        early.run(name, [*KFSEM, *args], cwd=ROOT)
    path = red_pairs_scene(early.folder, 33)  # 1,089 groupings: one progress note at 1,000
    command = [*KFSEM, "solve", STACKING, path, "--all", "--json"]
    early.run("progress piped", command)
    early.run("progress on a terminal", command, terminal=True)


def test_the_console_script_is_installed_and_has_a_version(early):
    start_early(early)  # nothing new when they were started before the first test
    version = early["version"].result()
    assert version.returncode == 0 and version.stdout.startswith("kfsem 0."), version.stderr


def test_real_runs_exit_with_the_documented_codes(early):
    start_early(early)
    results = [early[name].result() for name in REAL_RUNS]
    assert [r.returncode for r in results] == [0, 1, 2], [r.stderr for r in results]
    assert all("Traceback" not in r.stderr for r in results)
    assert "a grouping" in results[0].stdout and "no grouping exists" in results[1].stdout
    assert results[2].stdout == "" and "does not exist" in results[2].stderr


def test_progress_shows_on_a_terminal_only(early):
    start_early(early)
    piped, on_terminal = early["progress piped"].result(), early["progress on a terminal"].result()
    assert piped.returncode == 0 and piped.stderr == ""
    assert json.loads(piped.stdout)["count"] == 33 ** 2
    assert on_terminal.returncode == 0, on_terminal.stderr
    assert json.loads(on_terminal.stdout)["count"] == 33 ** 2
    # counted as the search finds them: by the thousand, or all at once from the join
    assert re.search(r"enumerating groupings: 1,(000|089) found", on_terminal.stderr)


def test_a_reader_closing_the_pipe_early_ends_the_output_quietly():
    # demo writes about 14 kB: more than one buffer, so the pipe closes in the middle of it;
    # the solve's reader goes away before a single byte is written.
    demo = subprocess.Popen([*KFSEM, "demo"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    solve = subprocess.Popen([*KFSEM, "solve", STACKING, scene("stacking", "case1")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    solve.stdout.close()  # what `| true` does
    assert demo.stdout.readline().startswith(b"== ")
    demo.stdout.close()  # what `| head -1` does
    for process, code in ((demo, 0), (solve, 1)):
        with process:
            stderr = process.stderr.read().decode()
            process.wait()
        assert "Traceback" not in stderr and "BrokenPipe" not in stderr, stderr
        assert process.returncode == code


def test_explain_fix_says_what_to_relax_in_words_and_json(capsys):
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case1"), "--fix")
    assert code == 1
    assert "to fix it (1):\n    - relax: c2 and c3 must have the same color" in out
    assert "then the scene has a grouping: c2 = O2, c3 = O1" in out
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case1"), "--fix", "2",
                       "--json")
    fixes = json.loads(out)["corrections"]
    assert code == 1 and fixes["status"] == "feasible" and len(fixes["corrections"]) == 1
    assert [r["id"] for r in fixes["corrections"][0]["relax"]] == ["equal:c2-c3:color"]
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "two_pairs"), "--fix",
                       "--json")
    assert code == 0 and json.loads(out)["corrections"] is None  # nothing to fix


def test_explain_fix_also_says_which_values_of_the_scene_to_change(capsys):
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case1"), "--fix", "2")
    assert code == 1
    assert "or change the scene (1, cost 1):\n    - if O1 had color 'blue' (it has 'green')" in out
    assert "or change the scene (2, cost 1):\n    - if O2 had color 'green' (it has 'blue')" in out
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case1"), "--fix",
                       "--json")
    (repair,) = json.loads(out)["repairs"]["repairs"]  # one of the two cheapest
    assert repair["changes"] in ([{"object": "O1", "attribute": "color", "now": "green",
                                   "wanted": "blue"}],
                                 [{"object": "O2", "attribute": "color", "now": "blue",
                                   "wanted": "green"}])
    assert repair["cost"] == 1 and repair["additions"] == []


def test_explain_cores_lists_every_independent_reason(capsys):
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case1"), "--cores", "9")
    assert code == 1 and "every independent reason (5):" in out
    assert "5. c2 and c3 must have the same color; c2 and c3 must be different objects" in out
    code, out, _ = run(capsys, "explain", STACKING, scene("stacking", "case1"), "--cores", "2",
                       "--json")
    cores = json.loads(out)["cores"]
    assert len(cores["cores"]) == 2 and cores["complete"] is False


def test_solve_with_an_objective_prints_the_cost_and_lists_cheapest_first(capsys):
    two = scene("stacking", "two_pairs")
    code, out, _ = run(capsys, "solve", STACKING, two, "--objective", "travel",
                       "--start", "0.6,0.2,0.3", "--json")
    data = json.loads(out)
    assert code == 0 and data["assignment"] == {"c2": "O4", "c3": "O2"} and data["cost"] > 0
    code, out, _ = run(capsys, "solve", STACKING, two, "--all", "--weight", "O4=1")
    assert code == 0 and out.index("-> O1") < out.index("-> O4") and "(cost 0.0000 m)" in out
    code, _, err = run(capsys, "solve", STACKING, two, "--weight", "O4")
    assert code == 2 and "write OBJECT=COST" in err
    code, _, err = run(capsys, "solve", STACKING, two, "--objective", "travel", "--start", "0,0")
    assert code == 2 and "write X,Y,Z" in err


def test_operator_rules_from_the_command_line(capsys):
    two = scene("stacking", "two_pairs")
    code, out, _ = run(capsys, "solve", STACKING, two, "--pin", "c2=O4", "--json")
    assert code == 0 and json.loads(out)["assignment"]["c2"] == "O4"
    code, out, _ = run(capsys, "solve", STACKING, two, "--exclude", "O1", "--all", "--json")
    assert code == 0 and all("O1" not in g["assignment"].values()
                             for g in json.loads(out)["groupings"])
    code, out, _ = run(capsys, "explain", STACKING, two, "--pin", "c2=O3")
    assert code == 1 and "c2 must be O3 (pinned by the operator)" in out
    code, out, _ = run(capsys, "solve", STACKING, scene("stacking", "case1"), "--relax",
                       "equal:c2-c3:color")
    assert code == 0 and "a grouping" in out
    code, _, err = run(capsys, "solve", STACKING, two, "--relax", "equal:c9-c3:color")
    assert code == 2 and "equal:c9-c3:color" in err
    code, out, _ = run(capsys, "solve", STACKING, two, "--workspace-sphere", "0,0,0,0.05")
    assert code == 1 and "workspace" in out


def test_solve_repeat_plans_every_repetition(capsys):
    two = scene("stacking", "two_pairs")
    code, out, _ = run(capsys, "solve", STACKING, two, "--repeat")
    assert code == 0 and "2 repetition(s)" in out and " repetition 2:" in out
    code, out, _ = run(capsys, "solve", STACKING, two, "--repeat", "1", "--json")
    data = json.loads(out)
    assert code == 0 and data["optimal"] and len(data["repetitions"]) == 1


def test_solve_repeat_says_why_a_plan_is_not_proven(capsys, monkeypatch):
    from kfsem_csp.reproduce import repetitions

    two = scene("stacking", "two_pairs")
    # as if the scene had more groupings and room for more repetitions than are packed
    monkeypatch.setattr(repetitions, "MAX_PACKED_GROUPINGS", 0)
    monkeypatch.setattr(repetitions, "MAX_PACKED_COPIES", 0)
    monkeypatch.setattr(repetitions, "_most_by_values", lambda *args: 3)
    code, out, _ = run(capsys, "solve", STACKING, two, "--repeat")
    assert code == 0 and "2 repetition(s) (too many to prove the most: a greedy plan" in out

    def out_of_time(*args, **kwargs):
        raise repetitions.TimeLimitReached

    monkeypatch.setattr(repetitions, "MAX_PACKED_COPIES", 64)
    monkeypatch.setattr(repetitions, "run_solver", out_of_time)
    code, out, _ = run(capsys, "solve", STACKING, two, "--repeat")  # exit 0: some to do
    assert code == 0 and "2 repetition(s) (the time limit came first" in out


def test_show_3d_writes_one_html_file(capsys, tmp_path):
    pytest.importorskip("plotly")
    out = tmp_path / "scene.html"
    code, text, _ = run(capsys, "show", STACKING, "--scene", scene("stacking", "two_pairs"),
                        "--3d", "-o", out)
    assert code == 0 and "Plotly.newPlot" in out.read_text(encoding="utf-8")
    # --3d without --scene: test_hostile_outputs.py, a usage error


def test_learn_reads_its_settings_from_a_yaml_file(capsys, tmp_path):
    pytest.importorskip("ruamel.yaml")
    settings = tmp_path / "settings.yaml"
    settings.write_text("range_rule: min_max\nattributes:\n  size: {w_max: 0.0}\n",
                        encoding="utf-8")
    out = tmp_path / "model.json"
    code, _, _ = run(capsys, "learn", DEMOS, "-o", out, "--config", settings)
    model = load_model(out)
    assert code == 0 and model.config.range_rule == "min_max"
    assert not any(c.id.endswith(":size") for c in model.constraints())


# ---- engines and the exported CP-SAT model ----------------------------------------------------

@pytest.mark.parametrize("engine", ["auto", "cp-sat", "search"])
def test_solve_and_explain_answer_alike_with_every_engine(capsys, engine):
    model, feasible = "models/stacking.json", "instances/stacking/scenes/case2.json"
    code, out, _ = run(capsys, "solve", model, feasible, "--engine", engine, "--json")
    assert code == 0 and json.loads(out)["assignment"] == {"c2": "O1", "c3": "O4"}
    code, out, _ = run(capsys, "explain", model, "instances/stacking/scenes/case1.json",
                       "--engine", engine, "--json")
    assert code == 1 and [c["id"] for c in json.loads(out)["core"]] == [
        "unary:c2:shape", "unary:c3:shape", "equal:c2-c3:color"]


def test_an_unknown_engine_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["solve", "models/stacking.json", "instances/stacking/scenes/case2.json",
              "--engine", "cpsat"])
    assert stopped.value.code == 2 and "invalid choice: 'cpsat'" in capsys.readouterr().err


def test_export_model_writes_a_loadable_model_and_never_overwrites(capsys, tmp_path):
    from ortools.sat.python import cp_model

    target = tmp_path / "case1.pbtxt"
    args = ("solve", "models/stacking.json", "instances/stacking/scenes/case1.json",
            "--export-model", target)
    code, out, _ = run(capsys, *args)
    assert code == 1 and "no grouping exists" in out  # solved as well
    loaded = cp_model.CpModel()
    loaded.proto.parse_text_format(target.read_text())
    assert loaded.validate() == ""
    solver = cp_model.CpSolver()
    assert solver.solve(loaded) == cp_model.INFEASIBLE
    assert solver.sufficient_assumptions_for_infeasibility()
    written = target.read_bytes()
    code, _, err = run(capsys, *args)
    assert code == 2 and "never overwritten" in err and target.read_bytes() == written
