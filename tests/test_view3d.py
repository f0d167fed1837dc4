"""The interactive 3-D view (view3d.py): one HTML page per scene."""

from __future__ import annotations

import itertools
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import kfsem_csp as kf
from kfsem_csp.cli import main
from kfsem_csp.results import Candidate, Explanation, Solution, Target

pytest.importorskip("plotly")
from kfsem_csp.view3d import SIZE, label_boxes, scene_figure, shape_of, write_scene_html  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SERVING_SCENES = ("scene1", "scene2", "scene3", "banana_on_plate")


def _meshes(figure) -> list:
    return [t for t in figure.data if t.type == "mesh3d"]


def _local(scene, k, mesh) -> np.ndarray:
    """The mesh's vertices in object k's own frame."""
    points = np.column_stack([mesh.x, mesh.y, mesh.z]).astype(float) - scene.positions[k]
    return Rotation.from_quat(scene.orientations[k]).inv().apply(points)


def _texts(figure) -> list[str]:
    """The labels, one string each, lines joined by spaces."""
    return [" ".join(note.text.replace("<br>", " ").split())
            for note in figure.layout.scene.annotations]


def _cluttered(n: int = 36, seed: int = 7) -> kf.Scene:
    """n small objects of every drawn kind, crowded on a 0.6 m square, turned at random."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    grid = np.array([(x, y) for x in range(side) for y in range(side)][:n], dtype=float)
    positions = np.column_stack([grid * 0.6 / side + rng.uniform(-0.01, 0.01, (n, 2)),
                                 rng.uniform(0.02, 0.05, n)])
    shapes = ("cube", "cylinder", "sphere", "Ball", "rectangle")
    return kf.Scene(object_ids=tuple(f"O{k}" for k in range(n)), positions=positions,
                    orientations=Rotation.random(n, random_state=seed).as_quat(),
                    extents=rng.uniform(0.02, 0.06, (n, 3)),
                    attributes={"shape": tuple(shapes[k % len(shapes)] for k in range(n)),
                                "color": tuple(("red", "blue", "green")[k % 3]
                                               for k in range(n))})


def _crowded_failure(scene: kf.Scene) -> Solution:
    """No grouping; three candidates for each of eight groups, with long reasons."""
    reasons = ("{g} must have shape 'cube'; {g} must have size between 0.035 and 0.045",
               "it fits every constraint alone, but no complete grouping uses it",
               "{g} and c3 must have the same color")
    closest = {f"c{g}": tuple(Candidate(scene.object_ids[(5 * g + k) % scene.n_objects],
                                           ("x",), reasons[k].format(g=f"c{g}"))
                              for k in range(3)) for g in range(2, 10)}
    return Solution(kf.SolveStatus.INFEASIBLE,
                       explanation=Explanation(kf.SolveStatus.INFEASIBLE, closest=closest))


def _crowded_grouping(scene: kf.Scene) -> Solution:
    """A grouping of twelve groups, one target at each chosen object."""
    chosen = {f"c{g}": scene.object_ids[3 * g] for g in range(12)}
    targets = tuple(Target(group, "closed" if g % 2 else "open",
                              tuple(scene.positions[scene.index_of(o)] + [0, 0, 0.03]),
                              (0.0, 0.0, 0.0, 1.0), o)
                    for g, (group, o) in enumerate(chosen.items()))
    return Solution(kf.SolveStatus.FEASIBLE, assignment=chosen, targets=targets)


# ------------------------------------------------------------------------------ solids


def test_shape_of_reads_the_shape_then_the_instance():
    scene = kf.Scene(object_ids=("A", "B", "C", "D", "E", "F"), positions=np.zeros((6, 3)),
                     orientations=np.tile([0, 0, 0, 1.0], (6, 1)), extents=np.ones((6, 3)),
                     attributes={"shape": ("Cylinder", "sphere", "rectangle", None, None, None),
                                 "instance": ("box", "box", "orange", "ball", "cup", "table")})
    assert [shape_of(scene, k) for k in range(6)] == ["cylinder", "ellipsoid", "box",
                                                      "ellipsoid", "cylinder", "box"]


def test_cubes_are_boxes_and_cylinders_cylinders_of_their_extent_pose_and_colour(
        bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "two_pairs")
    meshes = _meshes(scene_figure(model, scene))
    assert [m.color for m in meshes] == [c.lower() for c in scene.attributes["color"]]
    for k, mesh in enumerate(meshes):
        local, half = _local(scene, k, mesh), scene.extents[k] / 2
        assert np.allclose(local.min(axis=0), -half, atol=1e-6)
        assert np.allclose(local.max(axis=0), half, atol=1e-6)
        if scene.attributes["shape"][k] == "cube":
            assert len(local) == 8 and np.allclose(np.abs(local), half, atol=1e-6)
        else:  # a cylinder: rims at the top and the bottom, and the centres of both caps
            assert len(local) > 40 and np.allclose(np.abs(local[:, 2]), half[2], atol=1e-6)
            radius = np.hypot(local[:, 0] / half[0], local[:, 1] / half[1])
            assert np.allclose(radius[radius > 1e-6], 1.0, atol=1e-5)
            assert np.sum(radius < 1e-6) == 2


def test_fruit_are_ellipsoids_and_turned_solids_follow_their_pose(bundled_models,
                                                                 bundled_scene):
    model, scene = bundled_models["serving"], bundled_scene("serving", "scene1")
    meshes = _meshes(scene_figure(model, scene))
    fruit = [k for k in range(scene.n_objects) if scene.attributes["category"][k] == "fruit"]
    assert len(fruit) == 3
    for k in fruit:
        local, half = _local(scene, k, meshes[k]), scene.extents[k] / 2
        assert np.allclose(np.sum((local / half) ** 2, axis=1), 1.0, atol=1e-5)
        assert np.allclose(local.max(axis=0), half, atol=1e-6)
        assert len(meshes[k].i) > 100  # round, not a box's 12 triangles
    crowd = _cluttered()  # turned at random about every axis
    meshes = _meshes(scene_figure(model, crowd, _crowded_grouping(crowd)))
    for k in range(crowd.n_objects):
        local, half = _local(crowd, k, meshes[k]), crowd.extents[k] / 2
        assert np.allclose(np.abs(local).max(axis=0), half, atol=1e-6)


# ----------------------------------------------------------------------------- labels


def _assert_apart(boxes: list[tuple[str, np.ndarray]], figure=None) -> None:
    """No two boxes overlap, and all lie inside the scene (of the figure, else the usual)."""
    width, height = ((SIZE[0], SIZE[1]) if figure is None else
                     (figure.layout.width, figure.layout.height))
    height -= 90  # the title and the legend
    for text, box in boxes:
        assert box[0] >= 0 and box[1] >= 0 and box[2] <= width and box[3] <= height, text
    for (one, a), (other, b) in itertools.combinations(boxes, 2):
        apart = a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1]
        assert apart, f"{one!r} covers {other!r}"


@pytest.mark.parametrize("name", SERVING_SCENES)
def test_no_label_covers_another_in_the_serving_scenes(bundled_models, bundled_scene, name):
    figure = scene_figure(bundled_models["serving"], bundled_scene("serving", name))
    boxes = label_boxes(figure)
    assert len(boxes) >= 5
    _assert_apart(boxes, figure)


@pytest.mark.parametrize("solution", [_crowded_failure, _crowded_grouping])
def test_no_label_covers_another_in_a_cluttered_scene(bundled_models, solution):
    scene = _cluttered()
    figure = scene_figure(bundled_models["serving"], scene, solution(scene))
    boxes = label_boxes(figure)
    assert len(boxes) >= 12
    _assert_apart(boxes, figure)


def test_one_label_per_object_and_per_target(bundled_models, bundled_scene):
    model, scene = bundled_models["serving"], bundled_scene("serving", "scene1")
    solution = kf.solve(model, scene)
    texts = _texts(scene_figure(model, scene, solution))
    chosen = sorted(set(solution.assignment.values()))
    assert sorted(t.split(" [")[0] for t in texts if "[" in t) == chosen
    for group, object_id in solution.assignment.items():
        assert any(t.startswith(f"{object_id} [") and group in t for t in texts)
    assert sorted(t for t in texts if "[" not in t) == sorted(
        f"{t.group}: {t.gripper}" for t in solution.targets)
    assert "c2: closed" in texts


def test_labels_and_hover_texts_show_ids_as_written_not_as_markup(bundled_models):
    scene = kf.Scene(object_ids=("<b>O1</b>", "O&2"), positions=[[0, 0, 0.02], [0.2, 0, 0.02]],
                     orientations=[[0, 0, 0, 1.0]] * 2, extents=[[0.04] * 3] * 2,
                     attributes={"color": ("red", "<i>blue")})
    solution = Solution(kf.SolveStatus.FEASIBLE, assignment={"c2": "<b>O1</b>", "c3": "O&2"})
    figure = scene_figure(bundled_models["stacking"], scene, solution)
    assert sorted(_texts(figure)) == ["&lt;b&gt;O1&lt;/b&gt; [c2]", "O&amp;2 [c3]"]
    assert _meshes(figure)[1].hovertext == "O&amp;2<br>color: &lt;i&gt;blue"
    assert [m.color for m in _meshes(figure)] == ["red", "#b0b0b0"]  # no such colour: grey


# ----------------------------------------------------------------- rejected candidates


@pytest.mark.parametrize("task, name", [("serving", "banana_on_plate"), ("stacking", "case1")])
def test_every_rejected_candidate_is_outlined_and_labelled_with_what_rejected_it(
        bundled_models, bundled_scene, task, name):
    model, scene = bundled_models[task], bundled_scene(task, name)
    solution = kf.solve(model, scene)
    figure = scene_figure(model, scene, solution)
    texts = _texts(figure)
    closest = solution.explanation.closest
    candidates = {c.object_id for cs in closest.values() for c in cs}
    assert len([t for t in texts if " rejected for " in t]) == len(candidates)
    for group, cs in closest.items():
        for c in cs:
            label = next(t for t in texts if t.startswith(f"{c.object_id} rejected for "))
            reason = " ".join(c.reason.split())
            assert re.search(rf"(^|[ ,]){group}(, c\d+)*: {re.escape(reason)}", label), label
    red = [t for t in figure.data if t.type == "scatter3d" and t.legendgroup == "rejected"
           and t.line.color == "#c62828" and t.x[0] is not None]
    assert len(red) == len(candidates)  # each outlined
    assert "no grouping" in figure.layout.title.text


def test_a_scene_with_a_grouping_rejects_nothing(bundled_models, bundled_scene):
    figure = scene_figure(bundled_models["serving"], bundled_scene("serving", "scene2"))
    assert not any("rejected" in t for t in _texts(figure))
    groups = {t.legendgroup for t in figure.data if t.type == "mesh3d"}
    assert groups == {"chosen", "other"}


# ----------------------------------------------------------------------------- legend


def _legend(figure) -> dict[str, str]:
    return {t.legendgroup: t.name for t in figure.data if t.showlegend}


def test_the_legend_names_what_is_drawn(bundled_models, bundled_scene):
    model = bundled_models["serving"]
    grouping = scene_figure(model, bundled_scene("serving", "scene2"))
    assert set(_legend(grouping)) == {"chosen", "other", "targets"}
    failure = scene_figure(model, bundled_scene("serving", "banana_on_plate"))
    assert set(_legend(failure)) == {"rejected"}
    assert "rejected" in _legend(failure)["rejected"]
    for figure in (grouping, failure):  # each entry toggles its own kind, in its style
        entries = {t.legendgroup: t for t in figure.data if t.showlegend}
        for trace in figure.data:
            assert trace.legendgroup in entries or trace.name == "leader lines"
        for kind in ("chosen", "rejected"):
            if kind in entries:
                outline = next(t for t in figure.data if t.legendgroup == kind
                               and t.type == "scatter3d" and not t.showlegend)
                assert entries[kind].line.color == outline.line.color


# ------------------------------------------------------------------ plotly's script


def _write(bundled_models, bundled_scene, path, **options):
    write_scene_html(bundled_models["serving"], bundled_scene("serving", "scene1"), path,
                     **options)
    return path.read_text(encoding="utf-8")


def test_plotly_inline_by_default_or_from_the_cdn_beside_or_a_local_copy(
        bundled_models, bundled_scene, tmp_path):
    from plotly.offline import get_plotlyjs

    inline = _write(bundled_models, bundled_scene, tmp_path / "inline.html")
    assert "<html>" in inline and "Plotly.newPlot" in inline
    assert not re.search(r"<script[^>]+src=", inline)  # opens offline
    cdn = _write(bundled_models, bundled_scene, tmp_path / "cdn.html", plotly_js="cdn")
    assert re.search(r'<script[^>]+src="https://cdn\.plot\.ly/plotly-[\d.]+\.min\.js"', cdn)
    assert len(cdn) * 20 < len(inline)
    (tmp_path / "near").mkdir()
    beside = _write(bundled_models, bundled_scene, tmp_path / "near" / "v.html",
                    plotly_js="beside")
    assert re.search(r'<script[^>]+src="plotly\.min\.js"', beside)
    assert len(beside) * 20 < len(inline)
    assert (tmp_path / "near" / "plotly.min.js").read_text(encoding="utf-8") == get_plotlyjs()
    (tmp_path / "js").mkdir()
    copy = tmp_path / "js" / "plotly-copy.min.js"
    copy.write_text("/* a local copy */", encoding="utf-8")
    local = _write(bundled_models, bundled_scene, tmp_path / "near" / "w.html", plotly_js=copy)
    assert re.search(r'<script[^>]+src="\.\./js/plotly-copy\.min\.js"', local)
    assert len(local) * 20 < len(inline)
    assert copy.read_text(encoding="utf-8") == "/* a local copy */"


def test_plotly_sources_that_cannot_be_used_are_refused(bundled_models, bundled_scene,
                                                        tmp_path):
    with pytest.raises(kf.KfsemError, match="plotly_js: 'nowhere.js' is not a .js file"):
        _write(bundled_models, bundled_scene, tmp_path / "a.html", plotly_js="nowhere.js")
    other = tmp_path / "plotly.min.js"
    other.write_text("/* another version */", encoding="utf-8")
    with pytest.raises(kf.KfsemError, match="already exists and is not this plotly's script"):
        _write(bundled_models, bundled_scene, tmp_path / "b.html", plotly_js="beside")
    assert other.read_text(encoding="utf-8") == "/* another version */"
    assert not (tmp_path / "b.html").exists()
    with pytest.raises(kf.KfsemError, match="ending in .html"):
        _write(bundled_models, bundled_scene, tmp_path / "scene.png")


def test_kfsem_show_plotly_js(capsys, tmp_path):
    model = str(ROOT / "models" / "serving.json")
    scene = str(ROOT / "instances" / "serving" / "scenes" / "scene1.json")
    out = tmp_path / "cdn.html"
    assert main(["show", model, "--scene", scene, "--3d", "--plotly-js", "cdn", "-o",
                 str(out)]) == 0
    assert "cdn.plot.ly" in out.read_text(encoding="utf-8")
    for argv, said in ((["--3d", "--plotly-js", "nowhere.txt"], "argument --plotly-js: "
                        "'nowhere.txt' is not a .js file"),
                       (["--plotly-js", "cdn"], "--plotly-js needs --3d")):
        capsys.readouterr()
        with pytest.raises(SystemExit) as stopped:
            main(["show", model, "--scene", scene, *argv, "-o", str(tmp_path / "x.html")])
        err = capsys.readouterr().err
        assert stopped.value.code == 2 and said in err and "plotly_js" not in err


# ---------------------------------------------------------------------------- browser


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _rendered_boxes(dom: str) -> list[np.ndarray]:
    """The label boxes Chromium drew (left, top, right, bottom; pixels from the scene)."""
    found = re.findall(r'class="annotation-scene".*?translate\(([-\d.]+),([-\d.]+)\)">'
                       r'<rect class="bg" x="[-\d.]+" y="[-\d.]+" width="([\d.]+)" '
                       r'height="([\d.]+)"', dom)
    return [np.array([x, y - 90, x + w, y - 90 + h])
            for x, y, w, h in (map(float, box) for box in found)]


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed "
                    "(apt-get install chromium)")
def test_headless_chromium_draws_the_labels_where_they_were_placed(bundled_models,
                                                                   bundled_scene, tmp_path):
    page, shot = tmp_path / "scene.html", tmp_path / "scene.png"
    model, scene = bundled_models["serving"], bundled_scene("serving", "banana_on_plate")
    write_scene_html(model, scene, page, plotly_js="beside")  # also loads the copy beside
    done = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                           "--disable-quic", "--no-first-run", "--disable-background-networking",
                           "--disable-component-update", "--disable-sync",
                           f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1200,800",
                           "--virtual-time-budget=5000", f"--screenshot={shot}", "--dump-dom",
                           page.as_uri()], check=True, capture_output=True, timeout=120)
    drawn = _rendered_boxes(done.stdout.decode("utf-8"))
    placed = label_boxes(scene_figure(model, scene))
    assert len(drawn) == len(placed) == 5
    for box, (text, bound) in zip(drawn, placed):  # the projection is the browser's
        assert (box[:2] >= bound[:2] - 1).all() and (box[2:] <= bound[2:] + 1).all(), text
    _assert_apart([(str(k), box) for k, box in enumerate(drawn)])
    from matplotlib.image import imread

    pixels = imread(shot)[..., :3]
    green = (pixels[..., 1] > 0.4) & (pixels[..., 0] < 0.2) & (pixels[..., 2] < 0.2)
    assert green.mean() > 0.01  # the green plate is drawn, not a blank page
