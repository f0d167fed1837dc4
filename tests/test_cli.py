"""The kfsem command line, end to end through a subprocess."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from model_compare import differences
from builders import cube, cylinder
from builders import scene as scene_document

from kfsem_csp import enumerate_groupings, explain, load_model, load_scene, solve

ROOT = Path(__file__).resolve().parent.parent
STACKING = str(ROOT / "models" / "stacking.json")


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


def kfsem(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "kfsem_csp.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, stdin=subprocess.DEVNULL)


def test_console_script_is_installed():
    script = Path(sys.executable).parent / "kfsem"
    assert script.exists()
    result = subprocess.run([str(script), "--help"], capture_output=True, text=True)
    assert result.returncode == 0 and "learn" in result.stdout


def test_learn_writes_the_model_and_a_summary(tmp_path):
    output = tmp_path / "stacking.json"
    result = kfsem("learn", ROOT / "instances/stacking/demonstrations.json", "-o", output)
    assert result.returncode == 0, result.stderr
    assert "c2 and c3 must have the same color" in result.stdout
    assert differences(load_model(output).to_dict(), load_model(STACKING).to_dict()) == []
    assert result.stderr == ""  # piped: no progress noise


def test_solve_exit_0_and_json_matches_the_python_api():
    result = kfsem("solve", STACKING, scene("stacking", "case2"), "--json")
    assert result.returncode == 0, result.stderr
    expected = solve(load_model(STACKING), load_scene(scene("stacking", "case2"))).to_dict()
    assert json.loads(result.stdout) == json.loads(json.dumps(expected))


def test_solve_all_json_lists_every_grouping():
    result = kfsem("solve", STACKING, scene("stacking", "two_pairs"), "--all", "--json")
    assert result.returncode == 0
    expected = [s.to_dict() for s in enumerate_groupings(load_model(STACKING),
                                                         load_scene(scene("stacking", "two_pairs")))]
    assert json.loads(result.stdout) == json.loads(json.dumps(expected))
    assert len(expected) == 2
    limited = kfsem("solve", STACKING, scene("stacking", "two_pairs"), "--limit", "1", "--json")
    assert len(json.loads(limited.stdout)) == 1


def test_solve_prints_objects_with_attributes_and_targets():
    result = kfsem("solve", STACKING, scene("stacking", "case2"))
    assert result.returncode == 0
    assert "c2 grasp" in result.stdout and "color: yellow" in result.stdout
    assert "c2: close at (" in result.stdout and "c3: open  at (" in result.stdout


def test_no_grouping_exits_1_with_the_explanation():
    result = kfsem("solve", STACKING, scene("stacking", "case1"))
    assert result.returncode == 1
    assert "c2 and c3 must have the same color" in result.stdout
    assert "closest candidates" in result.stdout
    explained = kfsem("explain", STACKING, scene("stacking", "case1"), "--json")
    assert explained.returncode == 1
    expected = explain(load_model(STACKING), load_scene(scene("stacking", "case1"))).to_dict()
    assert json.loads(explained.stdout) == json.loads(json.dumps(expected))
    assert kfsem("explain", STACKING, scene("stacking", "case2")).returncode == 0


@pytest.mark.parametrize("args, message", [
    (("solve", STACKING, "missing.json"), "does not exist"),
    (("solve", "missing-model.json", scene("stacking", "case1")), "cannot read model file"),
    (("learn", ROOT / "instances/stacking/scenes/case1.json", "-o", "x.json"),
     "format is 'kfsem.scene/1'"),
    (("solve", STACKING, scene("stacking", "case1"), "--limit", "0"), "limit is 0"),
    (("show", STACKING, "-o", "picture.gif"), "ending in .png or .svg"),
])
def test_bad_input_exits_2_with_a_message_and_no_traceback(args, message, tmp_path):
    result = kfsem(*args, cwd=tmp_path)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_usage_errors_exit_2():
    result = kfsem("solve", STACKING)
    assert result.returncode == 2 and "usage" in result.stderr
    assert kfsem("frobnicate").returncode == 2


def test_demo_reports_every_bundled_scene():
    result = kfsem("demo")
    assert result.returncode == 0, result.stderr
    scenes = sorted(ROOT.glob("instances/*/scenes/*.json"))
    assert len(scenes) == 12
    for path in scenes:
        assert f"-- {path.parent.parent.name}/{path.stem}: " in result.stdout
    assert "-- stacking/two_pairs: 2 grouping(s)" in result.stdout
    assert "-- stacking/case1: 0 grouping(s)" in result.stdout
    assert "-- serving/banana_on_plate: 0 grouping(s)" in result.stdout
    assert "sphere" in result.stdout.split("-- serving/banana_on_plate")[1].split("--")[0]


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG"), (".svg", b"<?xml")])
def test_show_draws_the_model_and_a_scene(tmp_path, suffix, magic):
    pytest.importorskip("matplotlib")
    output = tmp_path / f"picture{suffix}"
    result = kfsem("show", STACKING, "--scene", scene("stacking", "case1"), "-o", output)
    assert result.returncode == 0, result.stderr
    assert output.read_bytes().startswith(magic)


def test_show_without_matplotlib_says_how_to_install_it(tmp_path):
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "from kfsem_csp.cli import main\n"
            f"sys.exit(main(['show', {STACKING!r}, '-o', 'x.png']))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=tmp_path, env={**os.environ})
    assert result.returncode == 2
    assert "pip install 'kfsem-csp[plot]'" in result.stderr
    assert "Traceback" not in result.stderr


def test_progress_shows_on_a_terminal_only(tmp_path):
    import pty

    path = red_pairs_scene(tmp_path, 60)
    command = [sys.executable, "-m", "kfsem_csp.cli", "solve", STACKING, str(path), "--all",
               "--json"]
    piped = subprocess.run(command, capture_output=True, text=True)
    assert piped.returncode == 0 and piped.stderr == ""
    assert len(json.loads(piped.stdout)) == 3600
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


def test_a_time_limit_reached_first_exits_3_never_1(tmp_path):
    path = red_pairs_scene(tmp_path, 300)
    result = kfsem("solve", STACKING, path, "--time-limit", "0.000001", "--json")
    assert result.returncode == 3
    assert json.loads(result.stdout)["status"] == "unknown"
    assert json.loads(result.stdout)["feasible"] is False


def test_learn_takes_settings_from_a_json_file(tmp_path):
    settings = tmp_path / "settings.json"
    settings.write_text('{"range_rule": "min_max"}')
    output = tmp_path / "figure2.json"
    result = kfsem("learn", ROOT / "instances/figure2/demonstrations.json", "-o", output,
                   "--config", settings)
    assert result.returncode == 0, result.stderr
    size = load_model(output).group("c2")["unary"]["size"]
    assert (size["low"], size["high"]) == pytest.approx((0.02, 0.04))
    settings.write_text('{"rangerule": "min_max"}')
    bad = kfsem("learn", ROOT / "instances/figure2/demonstrations.json", "-o", output,
                "--config", settings)
    assert bad.returncode == 2 and "unknown learning setting(s) ['rangerule']" in bad.stderr
