"""The operator's console (``kfsem serve``'s page at ``/``) in a real browser, against a real server.

An operator's walk through every step: learn from the bundled stacking demonstrations and read the
report; answer a question and see the model's version go up; load a scene, solve it, see the grouping
drawn in the 3-D view and the same assignment the API gives; list the alternatives with their
plausibility and show one; reject a scene question; load a scene without a grouping and read why and
what would help. Then what goes wrong: a broken scene file, a time limit too short to decide, and a
service that wants a token.

Every expectation is compared with what the API itself answers for the same request, so the test
checks that the page shows the service's answers, not only that it shows something. With
``KFSEM_SCREENSHOTS=1`` the step pictures of ``docs/console.md`` are written to ``docs/pictures/``;
otherwise to the test's temporary folder.

Needs Chromium at /usr/bin/chromium (never downloaded); skipped without it.
"""

from __future__ import annotations

import json
import os
import shutil
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from service_helpers import running_server

from kfsem_csp.results import Plausibility

CHROMIUM = shutil.which("chromium")

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="needs Chromium (/usr/bin/chromium)")

ROOT = Path(__file__).resolve().parent.parent
STACKING = ROOT / "instances" / "stacking"
DEMONSTRATIONS = STACKING / "demonstrations.json"
FEASIBLE = STACKING / "scenes" / "two_pairs.json"   # two red and two yellow: alternatives to show
INFEASIBLE = STACKING / "scenes" / "case1.json"     # a blue cube, a green cylinder: no grouping
PICTURES = ROOT / "docs" / "pictures"
BROWSER_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync"]
TOKEN = "shop-floor-7"

# The canvas's pixels: how many differ from the background, how many are a chosen object's red,
# how many the group labels' dark blue, and a hash of them all (to tell two pictures apart).
CANVAS_PIXELS = """(canvas) => {
  const data = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height).data;
  let painted = 0, red = 0, label = 0, hash = 2166136261;
  for (let i = 0; i < data.length; i += 4) {
    const [r, g, b] = [data[i], data[i + 1], data[i + 2]];
    if (r !== 247 || g !== 249 || b !== 251) painted++;
    if (r > 140 && g < 40 && b < 40) red++;
    if (r === 23 && g === 50 && b === 77) label++;
    hash = Math.imul(hash ^ r ^ (g << 8) ^ (b << 16), 16777619) >>> 0;
  }
  return {painted, red, label, hash, total: canvas.width * canvas.height};
}"""


# ------------------------------------------------------------------------------ fixtures

@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with running_server(tmp_path_factory.mktemp("store"), "--workers", "1") as base:
        yield base


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from playwright.sync_api import expect, sync_playwright

    # expect() waits 5 s by default: too short for a loaded 2-core CI machine, where a
    # worker may still be warming up (an expectation met is met at once, whatever this is).
    expect.set_options(timeout=30_000)
    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=BROWSER_ARGS)
        yield chromium
        chromium.close()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    """A fresh page (its own session storage); any uncaught script error fails the test."""
    context = browser.new_context(viewport={"width": 1280, "height": 900}, device_scale_factor=1)
    page = context.new_page()
    page.set_default_timeout(30_000)
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    yield page
    context.close()
    assert not errors, f"the console's script failed: {errors}"


def call(base: str, method: str, path: str, body: bytes | dict | None = None,
         token: str | None = None) -> tuple[int, Any]:
    """The API's own answer (status, JSON), to compare the page with."""
    data = body if isinstance(body, bytes) or body is None else json.dumps(body).encode()
    request = urllib.request.Request(base + path, data=data, method=method)
    if data is not None:
        request.add_header("Content-Type", "application/json")
    if token:
        request.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(request, timeout=60) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


def shot(page: Any, top: Any, name: str, tmp_path: Path, bottom: Any = None) -> Path:
    """A screenshot of the page from the top of element ``top`` to the bottom of ``bottom``
    (``top`` itself by default): into docs/pictures with KFSEM_SCREENSHOTS=1, else into the
    test's folder. Taken of the whole page scrolled to its top, clipped, so that the sticky
    header stays at the top instead of across the picture."""
    folder = PICTURES if os.environ.get("KFSEM_SCREENSHOTS") == "1" else tmp_path
    path = folder / name
    page.evaluate("window.scrollTo(0, 0)")
    first, last = top.bounding_box(), (bottom or top).bounding_box()
    assert first is not None and last is not None
    page.screenshot(path=str(path), full_page=True,
                    clip={"x": first["x"] - 4, "y": first["y"] - 4, "width": first["width"] + 8,
                          "height": last["y"] + last["height"] - first["y"] + 8})
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return path


def shown_assignment(page: Any) -> dict[str, str]:
    rows = page.locator("[data-testid=assignment-row]")
    return {rows.nth(i).get_attribute("data-group"): rows.nth(i).locator("td.object").inner_text()
            for i in range(rows.count())}


def lines_of(page: Any, testid: str) -> list[str]:
    """The lines a text box shows, as the service wrote them less their indentation."""
    return page.locator(f"[data-testid={testid}] [data-testid=line]").all_text_contents()


def expect_version(page: Any, version: int) -> None:
    from playwright.sync_api import expect

    expect(page.get_by_test_id("current-version")).to_have_text(str(version))


# ------------------------------------------------------------------------------ the walk

def test_console_walks_every_step(server: str, page: Any, tmp_path: Path) -> None:
    from playwright.sync_api import expect

    page.goto(server + "/")
    expect(page.get_by_test_id("health")).to_contain_text("service ok")

    # 1. learn from the demonstrations and read the report
    page.get_by_test_id("demos-file").set_input_files(str(DEMONSTRATIONS))
    expect(page.get_by_test_id("demos-summary")).to_contain_text("valid kfsem.demonstrations/1")
    page.get_by_test_id("model-name").fill("stacking")
    page.get_by_test_id("learn-button").click()
    expect(page.get_by_test_id("learn-version")).to_have_text("1")
    expect_version(page, 1)
    status, report = call(server, "GET", "/api/models/stacking/report?version=1")
    assert status == 200
    report = report["report"]
    expect(page.get_by_test_id("report-doubtful")).to_contain_text(str(report["doubtful"]))
    assert page.get_by_test_id("report-suggestions").locator("li").all_inner_texts() \
        == report["suggestions"]
    assert report["suggestions"] and all(count == report["demonstrations"]
                                         for count in report["support"].values())
    expect(page.get_by_test_id("report-support")).to_contain_text(
        f"supported by all {report['demonstrations']} demonstrations")
    expect(page.get_by_test_id("model-select")).to_have_value("stacking")
    shot(page, page.get_by_test_id("step-learn"), "console-1-learn.png", tmp_path)

    # 2. the questions: the API's list, a "no" making version 2, a skip hiding one client-side
    _, asked = call(server, "GET", "/api/models/stacking/questions?version=1")
    questions = page.get_by_test_id("question")
    expect(questions).to_have_count(len(asked["questions"]))
    assert questions.locator(".sentence").all_inner_texts() == [q["question"] for q in asked["questions"]]
    first = asked["questions"][0]
    questions.first.get_by_test_id("answer-no").click()
    expect_version(page, 2)
    expect(page.get_by_test_id("questions-list")).to_have_attribute("data-version", "2")
    expect(page.get_by_test_id("answer-result")).to_contain_text("version 2 (the constraint is dropped)")
    _, model = call(server, "GET", "/api/models/stacking")
    assert model["newest"] == 2
    _, asked = call(server, "GET", "/api/models/stacking/questions?version=2")
    assert first["about"] not in [q["about"] for q in asked["questions"]]
    expect(questions).to_have_count(len(asked["questions"]))
    skipped = asked["questions"][0]["question"]
    questions.first.get_by_test_id("answer-skip").click()
    expect(questions).to_have_count(len(asked["questions"]) - 1)
    assert skipped not in questions.locator(".sentence").all_inner_texts()
    expect(page.get_by_test_id("questions-unskip")).to_be_visible()
    shot(page, page.get_by_test_id("step-questions"), "console-2-questions.png", tmp_path)

    # 3. a scene: solved, drawn, and the same assignment as the API's
    canvas = page.get_by_test_id("scene-canvas")
    page.get_by_test_id("scene-file").set_input_files(str(FEASIBLE))
    expect(page.get_by_test_id("scene-summary")).to_contain_text("valid kfsem.scene/1 (4 objects)")
    expect(canvas).to_have_attribute("data-objects", "4")
    unsolved = canvas.evaluate(CANVAS_PIXELS)
    assert unsolved["painted"] > unsolved["total"] // 50 and unsolved["label"] == 0
    page.get_by_test_id("solve-button").click()
    expect(page.get_by_test_id("solve-status")).to_have_attribute("data-status", "feasible")
    _, solved = call(server, "POST", "/api/models/stacking/solve?version=2&plausibility=true",
                     FEASIBLE.read_bytes())
    solution = solved["solution"]
    assert shown_assignment(page) == solution["assignment"]
    expect(canvas).to_have_attribute("data-highlighted", ",".join(sorted(solution["assignment"].values())))
    expect(canvas).to_have_attribute("data-targets", str(len(solution["targets"])))
    drawn = canvas.evaluate(CANVAS_PIXELS)
    assert drawn["label"] > 100, "no group label drawn"
    assert drawn["red"] > 50, "the chosen red objects are not drawn in red"
    assert drawn["hash"] != unsolved["hash"]
    # a drag turns the view, the wheel zooms it, a double-click puts it back as it was
    canvas.scroll_into_view_if_needed()
    frame = canvas.bounding_box()
    assert frame is not None
    middle = (frame["x"] + frame["width"] / 2, frame["y"] + frame["height"] / 2)
    page.mouse.move(*middle)
    page.mouse.down()
    page.mouse.move(middle[0] + 120, middle[1] + 40, steps=4)
    page.mouse.up()
    turned = canvas.evaluate(CANVAS_PIXELS)
    assert turned["hash"] != drawn["hash"] and turned["label"] > 100
    drawings = canvas.get_attribute("data-drawn")
    page.mouse.wheel(0, -400)
    expect(canvas).not_to_have_attribute("data-drawn", drawings or "")
    assert canvas.evaluate(CANVAS_PIXELS)["hash"] not in (turned["hash"], drawn["hash"])
    canvas.dblclick()
    assert canvas.evaluate(CANVAS_PIXELS)["hash"] == drawn["hash"]
    # the console words the plausibility as the service's own text does
    plausibility = page.get_by_test_id("plausibility-text").inner_text()
    assert plausibility.removeprefix("Plausibility: ").rstrip(".") in " ".join(solved["text"])
    assert lines_of(page, "solution-text") == [line.strip() for line in solved["text"]]
    expect(page.get_by_test_id("target-row")).to_have_count(len(solution["targets"]))
    expect(page.get_by_test_id("alternative").first).to_be_visible()
    shot(page, page.get_by_test_id("step-scene"), "console-3-solved.png", tmp_path,
         bottom=page.locator(".scene-layout"))

    # alternatives with their plausibility: the API's page of groupings, one shown on click
    _, listed = call(server, "POST", "/api/models/stacking/groupings?version=2&plausible=true&limit=20",
                     FEASIBLE.read_bytes())
    alternatives = page.get_by_test_id("alternative")
    expect(page.get_by_test_id("alternatives-list")).to_have_attribute("data-version", "2")
    expect(alternatives).to_have_count(len(listed["groupings"]))
    texts = alternatives.locator(".grouping").all_inner_texts()
    assert texts == [", ".join(f"{g} → {o}" for g, o in grouping["assignment"].items())
                     for grouping in listed["groupings"]]
    shares = alternatives.locator("[data-testid=alternative-plausibility]").all_inner_texts()
    # each in the library's own words (Plausibility.text()), after its share in per cent
    for text, grouping in zip(shares, listed["groupings"]):
        judged = grouping["plausibility"]
        words = Plausibility(judged["accepting"], judged["readings"], tuple(judged["needs"]),
                             tuple(tuple(kept) for kept in judged["together"])).text()
        assert text.endswith(f" % — {words}"), (text, words)
    doubtful = next(i for i, g in enumerate(listed["groupings"]) if g["plausibility"]["share"] < 1)
    other = listed["groupings"][doubtful]
    assert other["assignment"] != solution["assignment"]
    assert "readings of the demonstrations accept this (those where" in shares[doubtful]
    alternatives.nth(doubtful).click()
    expect(canvas).to_have_attribute("data-highlighted", ",".join(sorted(other["assignment"].values())))
    expect(alternatives.nth(doubtful)).to_have_attribute("aria-pressed", "true")
    assert canvas.evaluate(CANVAS_PIXELS)["hash"] != drawn["hash"]

    # the scene's questions, next to the alternatives; a rejection makes version 3 and re-solves
    _, scene_asked = call(server, "POST", "/api/models/stacking/questions?version=2", FEASIBLE.read_bytes())
    scene_questions = page.get_by_test_id("scene-question")
    expect(page.get_by_test_id("scene-questions-list")).to_have_attribute("data-version", "2")
    expect(scene_questions).to_have_count(len(scene_asked["questions"]))
    assert scene_questions.locator(".sentence").all_inner_texts() \
        == [q["question"] for q in scene_asked["questions"]]
    assert all(q.get("grouping") for q in scene_asked["questions"])
    shot(page, page.locator(".scene-layout"), "console-4-alternatives.png", tmp_path,
         bottom=page.get_by_test_id("alternatives-panel"))
    rejected = scene_asked["questions"][0]
    scene_questions.first.get_by_test_id("scene-reject").click()
    expect_version(page, 3)
    expect(page.get_by_test_id("solve-status")).to_contain_text("version 3")
    expect(page.get_by_test_id("scene-questions-list")).to_have_attribute("data-version", "3")
    expect(page.get_by_test_id("alternatives-list")).to_have_attribute("data-version", "3")
    _, scene_asked = call(server, "POST", "/api/models/stacking/questions?version=3", FEASIBLE.read_bytes())
    expect(scene_questions).to_have_count(len(scene_asked["questions"]))
    assert rejected["question"] not in scene_questions.locator(".sentence").all_inner_texts()
    _, model = call(server, "GET", "/api/models/stacking")
    assert model["versions"] == [1, 2, 3]

    # 4. a scene without a grouping: why, and what would help, in the service's sentences
    page.get_by_test_id("scene-file").set_input_files(str(INFEASIBLE))
    expect(page.get_by_test_id("scene-summary")).to_contain_text("valid kfsem.scene/1 (2 objects)")
    expect(page.get_by_test_id("grouping-panel")).to_be_hidden()
    page.get_by_test_id("solve-button").click()
    expect(page.get_by_test_id("solve-status")).to_have_attribute("data-status", "infeasible")
    expect(page.get_by_test_id("step-failed")).to_be_visible()
    _, failed = call(server, "POST", "/api/models/stacking/solve?version=3", INFEASIBLE.read_bytes())
    assert failed["solution"]["feasible"] is False
    assert page.get_by_test_id("failure-reason").all_inner_texts() \
        == failed["solution"]["explanation"]["reasons"]
    for what, testid in [("explain", "explain-text"), ("corrections", "corrections-text"),
                         ("repairs", "repairs-text")]:
        _, answer = call(server, "POST", f"/api/models/stacking/{what}?version=3", INFEASIBLE.read_bytes())
        assert answer["text"], what
        expect(page.get_by_test_id(testid).get_by_test_id("line")).to_have_count(len(answer["text"]))
        assert lines_of(page, testid) == [line.strip() for line in answer["text"]]
    expect(page.get_by_test_id("corrections-text")).to_contain_text("relax:")
    expect(page.get_by_test_id("repairs-text")).to_contain_text("then the scene has a grouping")
    expect(canvas).to_have_attribute("data-highlighted", "")
    expect(page.get_by_test_id("alternatives-panel")).to_be_hidden()
    expect(page.get_by_test_id("error")).to_be_hidden()
    shot(page, page.get_by_test_id("step-failed"), "console-5-failed.png", tmp_path)


# ------------------------------------------------------------------------------ what goes wrong

def test_bad_files_show_the_services_message(server: str, page: Any, tmp_path: Path) -> None:
    from playwright.sync_api import expect

    status, _ = call(server, "POST", "/api/models/checked/learn", DEMONSTRATIONS.read_bytes())
    assert status == 201
    page.goto(server + "/")
    # the picker lists the stored model; using it shows its report and its questions
    expect(page.get_by_test_id("model-select").locator("option[value=checked]")).to_have_count(1)
    page.get_by_test_id("model-select").select_option("checked")
    expect(page.get_by_test_id("version-select")).to_have_value("1")
    page.get_by_test_id("model-use").click()
    expect(page.get_by_test_id("current-model")).to_have_text("checked")
    expect(page.get_by_test_id("report-doubtful")).to_be_visible()
    expect(page.get_by_test_id("question").first).to_be_visible()
    error = page.get_by_test_id("error")
    expect(error).to_be_hidden()

    # a scene with a misspelt key: the service's message, when chosen and again on Solve
    scene = json.loads(FEASIBLE.read_text(encoding="utf-8"))
    scene["objects"][1]["colour"] = "red"
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps(scene, indent=1), encoding="utf-8")
    status, refused = call(server, "POST", "/api/models/checked/solve", broken.read_bytes())
    assert status == 400
    page.get_by_test_id("scene-file").set_input_files(str(broken))
    expect(error).to_be_visible()
    expect(page.get_by_test_id("error-message")).to_have_text(refused["error"]["message"])
    expect(page.get_by_test_id("error-place")).to_have_text("parts: objects/1")
    expect(page.get_by_test_id("scene-summary")).to_contain_text("not valid")
    page.get_by_test_id("error-close").click()
    expect(error).to_be_hidden()
    page.get_by_test_id("solve-button").click()
    expect(page.get_by_test_id("error-message")).to_have_text(refused["error"]["message"])
    expect(page.get_by_test_id("solve-status")).to_be_hidden()

    # not JSON at all: the service's line and column
    cut = tmp_path / "cut.json"
    cut.write_text(FEASIBLE.read_text(encoding="utf-8")[:200], encoding="utf-8")
    _, refused = call(server, "POST", "/api/validate", cut.read_bytes())
    page.get_by_test_id("scene-file").set_input_files(str(cut))
    expect(page.get_by_test_id("error-message")).to_have_text(refused["error"]["message"])
    assert "line" in refused["error"]["message"]

    # demonstrations where a scene belongs
    page.get_by_test_id("scene-file").set_input_files(str(DEMONSTRATIONS))
    expect(page.get_by_test_id("error-message")).to_contain_text("a kfsem.scene/1 file is needed here")

    # a time limit too short to decide anything: status unknown, not "no grouping"
    page.get_by_test_id("scene-file").set_input_files(str(FEASIBLE))
    expect(page.get_by_test_id("scene-summary")).to_contain_text("valid kfsem.scene/1")
    expect(error).to_be_hidden()
    page.get_by_test_id("time-limit").fill("0.000000001")
    page.get_by_test_id("solve-button").click()
    expect(page.get_by_test_id("solve-status")).to_have_attribute("data-status", "unknown")
    expect(page.get_by_test_id("solve-status")).to_contain_text("Status unknown")
    expect(page.get_by_test_id("step-failed")).to_be_hidden()
    expect(page.get_by_test_id("grouping-panel")).to_be_hidden()


def test_the_scene_the_robot_solved_last(server: str, page: Any) -> None:
    from playwright.sync_api import expect

    status, _ = call(server, "POST", "/api/models/robot/learn", DEMONSTRATIONS.read_bytes())
    assert status == 201
    page.goto(server + "/")
    page.get_by_test_id("model-select").select_option("robot")
    page.get_by_test_id("model-use").click()
    expect(page.get_by_test_id("current-model")).to_have_text("robot")
    page.get_by_test_id("scene-last").click()
    expect(page.get_by_test_id("error-message")).to_contain_text("no scene has been solved")
    # the robot solves a scene; the console shows that scene, solved again
    _, solved = call(server, "POST", "/api/models/robot/solve", FEASIBLE.read_bytes())
    page.get_by_test_id("scene-last").click()
    expect(page.get_by_test_id("solve-status")).to_have_attribute("data-status", "feasible")
    expect(page.get_by_test_id("error")).to_be_hidden()
    expect(page.get_by_test_id("scene-summary")).to_have_text("the last scene solved with robot (4 objects)")
    assert shown_assignment(page) == solved["solution"]["assignment"]
    expect(page.get_by_test_id("scene-canvas")).to_have_attribute(
        "data-highlighted", ",".join(sorted(solved["solution"]["assignment"].values())))


def test_a_token_is_asked_for_and_sent(browser: Any, tmp_path: Path) -> None:
    from playwright.sync_api import expect

    with running_server(tmp_path / "store", "--workers", "1", "--token", TOKEN) as base:
        status, _ = call(base, "POST", "/api/models/guarded/learn", DEMONSTRATIONS.read_bytes(), token=TOKEN)
        assert status == 201
        context = browser.new_context(viewport={"width": 1280, "height": 900})
        page = context.new_page()
        page.goto(base + "/")
        expect(page.get_by_test_id("token-panel")).to_be_visible()
        expect(page.get_by_test_id("health")).to_have_text("service needs a token")
        page.get_by_test_id("token-input").fill("not-the-token")
        page.get_by_test_id("token-save").click()
        _, refused = call(base, "GET", "/api/health", token="not-the-token")
        expect(page.get_by_test_id("error-message")).to_have_text(refused["error"]["message"])
        expect(page.get_by_test_id("token-panel")).to_be_visible()
        page.get_by_test_id("token-input").fill(TOKEN)
        page.get_by_test_id("token-save").click()
        expect(page.get_by_test_id("health")).to_contain_text("service ok")
        expect(page.get_by_test_id("token-panel")).to_be_hidden()
        expect(page.get_by_test_id("model-select")).to_have_value("guarded")
        # the token stays for the tab: a reload needs no second asking
        page.reload()
        expect(page.get_by_test_id("health")).to_contain_text("service ok")
        context.close()

        # ?token=... in the address, taken once and removed from it
        context = browser.new_context()
        page = context.new_page()
        page.goto(f"{base}/?token={TOKEN}")
        expect(page.get_by_test_id("health")).to_contain_text("service ok")
        assert "token" not in page.url
        assert page.evaluate("sessionStorage.getItem('kfsem-console-token')") == TOKEN
        page.get_by_test_id("model-use").click()
        expect(page.get_by_test_id("current-model")).to_have_text("guarded")
        expect(page.get_by_test_id("token-panel")).to_be_hidden()
        context.close()
