"""The interactive 3-D view (view3d.py): one self-contained HTML file per scene."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

import kfsem_csp as kf

pytest.importorskip("plotly")
from kfsem_csp.view3d import scene_figure, write_scene_html  # noqa: E402


def test_every_object_is_a_box_in_its_colour_and_the_chosen_ones_are_labelled(
        bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "two_pairs")
    solution = kf.solve(model, scene)
    figure = scene_figure(model, scene, solution)
    boxes = [t for t in figure.data if t.type == "mesh3d"]
    assert len(boxes) == scene.n_objects
    assert [b.color for b in boxes] == [c.lower() for c in scene.attributes["color"]]
    for k, box in enumerate(boxes):  # centred on the object, edges as long as its extent
        corners = np.column_stack([box.x, box.y, box.z])
        assert np.allclose(corners.mean(axis=0), scene.positions[k], atol=1e-12)
        edges = [np.linalg.norm(corners[bit] - corners[0]) for bit in (4, 2, 1)]  # x, y, z
        assert np.allclose(edges, scene.extents[k], atol=1e-12)
    texts = [t.text[0] for t in figure.data if t.type == "scatter3d" and t.mode == "text"]
    for group, object_id in solution.assignment.items():
        assert any(text.startswith(f"{object_id} [") and group in text for text in texts)
    assert sum(1 for t in figure.data if t.type == "scatter3d" and t.mode == "lines") == \
        3 * len(solution.targets)  # three axes per target
    assert {"c2: close", "c3: open"} <= set(texts)


def test_a_scene_with_no_grouping_shows_the_closest_candidates_and_why(bundled_models,
                                                                      bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "case1")
    figure = scene_figure(model, scene)
    texts = [t.text[0] for t in figure.data if t.type == "scatter3d" and t.mode == "text"]
    assert any("rejected" in t or "must" in t for t in texts)
    assert "no grouping" in figure.layout.title.text


def test_the_html_is_one_file_that_needs_no_network(bundled_models, bundled_scene, tmp_path):
    path = tmp_path / "scene.html"
    write_scene_html(bundled_models["serving"], bundled_scene("serving", "scene1"), path)
    html = path.read_text(encoding="utf-8")
    assert "<html>" in html and "Plotly.newPlot" in html
    assert not re.search(r'<script[^>]+src="https?://', html)  # the script is inlined
    with pytest.raises(kf.KfsemError, match="ending in .html"):
        write_scene_html(bundled_models["serving"], bundled_scene("serving", "scene1"),
                         tmp_path / "scene.png")


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed "
                    "(apt-get install chromium)")
def test_headless_chromium_renders_the_view(bundled_models, bundled_scene, tmp_path):
    page, shot = tmp_path / "scene.html", tmp_path / "scene.png"
    write_scene_html(bundled_models["serving"], bundled_scene("serving", "scene1"), page)
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                    "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync",
                    f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1200,800",
                    "--virtual-time-budget=5000", f"--screenshot={shot}", page.as_uri()],
                   check=True, capture_output=True, timeout=120)
    picture = shot.read_bytes()
    assert picture.startswith(b"\x89PNG")
    from matplotlib.image import imread

    pixels = imread(shot)[..., :3]
    green = (pixels[..., 1] > 0.4) & (pixels[..., 0] < 0.2) & (pixels[..., 2] < 0.2)
    assert green.mean() > 0.01  # the green plate is drawn, not a blank page
