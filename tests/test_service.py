"""kfsem serve's JSON API (kfsem_csp.service): each route answers what the Python API
answers, bad requests get a 4xx carrying the KfsemError, limits hold, the store keeps every
version. Most tests drive the ASGI app in-process (with its real worker processes); those
at the end run the kfsem serve command."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import jsonschema
import psutil
import pytest
import test_schemas
from service_helpers import KFSEM, running_server
from starlette.testclient import TestClient

import kfsem_csp as kf
from kfsem_csp import schemas
from kfsem_csp.cli.serve import _listening
from kfsem_csp.errors import KfsemError
from kfsem_csp.io.model_file import model_text
from kfsem_csp.service.api import ROUTES
from kfsem_csp.service.app import Settings, create_app
from kfsem_csp.service.pool import Cut, WorkerPool
from kfsem_csp.service.work import Request, Response, _solution_text, checked

ROOT = Path(__file__).resolve().parent.parent
STACKING = ROOT / "instances" / "stacking"
SERVING = ROOT / "instances" / "serving"


def _bytes(path: Path) -> bytes:
    return path.read_bytes()


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("store")


@pytest.fixture(scope="module")
def client(store: Path) -> Any:
    app = create_app(Settings(store=store, workers=2, time_limit=30))
    with TestClient(app) as client:
        for name in ("stacking", "serving"):
            answer = client.post(f"/api/models/{name}", content=_bytes(ROOT / "models" / f"{name}.json"))
            assert answer.status_code == 201, answer.text
        yield client


def _scene(path: Path) -> kf.Scene:
    return kf.load_scene(path)


# ---------------------------------------------------------------------------- the store

def test_health_and_listing(client: Any) -> None:
    assert client.get("/api/health").json() == {"status": "ok", "version": kf.__version__,
                                                 "workers": 2}
    listed = {m["name"]: m["versions"] for m in client.get("/api/models").json()["models"]}
    assert listed["stacking"] == [1] and listed["serving"] == [1]


def test_a_stored_version_is_the_model_file_and_a_new_one_never_overwrites(client: Any,
                                                                          store: Path) -> None:
    body = _bytes(ROOT / "models" / "sorting.json")
    first = client.post("/api/models/sorting-copy", content=body).json()
    second = client.post("/api/models/sorting-copy", content=body).json()
    assert (first["version"], second["version"]) == (1, 2)
    stored = client.get("/api/models/sorting-copy/versions/1")
    assert stored.status_code == 200
    assert kf.model_from_dict(stored.json()) == kf.load_model(ROOT / "models" / "sorting.json")
    assert client.get("/api/models/sorting-copy").json() == {
        "name": "sorting-copy", "versions": [1, 2], "newest": 2}
    # a restart (a new app on the same folder) finds every version
    assert kf.ModelStore(store).versions("sorting-copy") == [1, 2]


def test_a_restarted_service_finds_every_version(tmp_path: Path) -> None:
    body = _bytes(ROOT / "models" / "stacking.json")
    with TestClient(create_app(Settings(store=tmp_path, workers=1))) as first:
        assert [first.post("/api/models/kept", content=body).json()["version"]
                for _ in range(3)] == [1, 2, 3]
    with TestClient(create_app(Settings(store=tmp_path, workers=1))) as second:
        assert second.get("/api/models/kept").json()["versions"] == [1, 2, 3]
        assert second.post("/api/models/kept", content=body).json()["version"] == 4


def test_learn_stores_what_the_library_learns_with_its_report(client: Any) -> None:
    answer = client.post("/api/models/learned/learn", content=_bytes(STACKING / "demonstrations.json"))
    assert answer.status_code == 201, answer.text
    document = answer.json()
    demonstrations = kf.load_demonstrations(STACKING / "demonstrations.json")
    expected = kf.learn(demonstrations)
    stored = client.get(f"/api/models/learned/versions/{document['version']}").json()
    assert model_text(kf.model_from_dict(stored)) == model_text(expected)
    report = kf.learning_report(expected, demonstrations)
    assert document["report"]["support"] == dict(report.support)
    assert document["report_text"] == report.lines()
    assert document["doubtful"] == list(expected.doubtful)
    paper = client.post("/api/models/learned-paper/learn?paper=true",
                        content=_bytes(STACKING / "demonstrations.json")).json()
    stored = client.get(f"/api/models/learned-paper/versions/{paper['version']}").json()
    assert kf.model_from_dict(stored).config == kf.LearningConfig.paper()


# ---------------------------------------------------------------------------- scenes

def test_solve_answers_the_library_solution_and_its_ros_layout(client: Any) -> None:
    model = kf.load_model(ROOT / "models" / "stacking.json")
    scene_path = STACKING / "scenes" / "case2.json"
    answer = client.post("/api/models/stacking/solve?approach=0.05", content=_bytes(scene_path))
    assert answer.status_code == 200, answer.text
    document = answer.json()
    expected = kf.solve(model, _scene(scene_path))
    assert document["solution"] == json.loads(json.dumps(expected.to_dict(0.05)))
    jsonschema.validate(document["solution"], schemas.schema("solution"))
    ros = document["ros"]
    assert [t["group"] for t in ros["targets"]] == [t.group for t in expected.targets]
    assert ros["pose_array"]["poses"] == [t["pose"] for t in document["solution"]["targets"]]
    assert [t["gripper"] for t in ros["targets"]] == [t.gripper for t in expected.targets]
    assert all(t["header"]["frame_id"] == model.frame for t in ros["targets"])
    assert [t["child_frame_id"] for t in ros["tf_static"]["transforms"]] == [
        "kfsem/c2", "kfsem/c2_approach", "kfsem/c3", "kfsem/c3_approach"]
    assert any("grasp" in line for line in document["text"])
    # the console can show the scene the robot last saw
    assert client.get("/api/models/stacking/scene").content == _bytes(scene_path)
    assert client.get("/api/models/sorting-never/scene").status_code == 404


def test_an_infeasible_scene_is_explained_in_words(client: Any) -> None:
    model = kf.load_model(ROOT / "models" / "stacking.json")
    scene_path = STACKING / "scenes" / "case1.json"
    document = client.post("/api/models/stacking/solve", content=_bytes(scene_path)).json()
    assert document["solution"]["status"] == "infeasible" and document["ros"] is None
    assert document["text"] == list(kf.explain(model, _scene(scene_path)).lines())
    explained = client.post("/api/models/stacking/explain", content=_bytes(scene_path)).json()
    assert explained["explanation"] == kf.explain(model, _scene(scene_path)).to_dict()
    fixed = client.post("/api/models/stacking/corrections", content=_bytes(scene_path)).json()
    assert fixed["corrections"] == kf.corrections(model, _scene(scene_path)).to_dict()
    assert fixed["text"] == list(kf.corrections(model, _scene(scene_path)).lines())
    repaired = client.post("/api/models/stacking/repairs?limit=2", content=_bytes(scene_path)).json()
    assert repaired["repairs"] == json.loads(json.dumps(
        kf.repairs(model, _scene(scene_path), limit=2).to_dict()))
    feasible = client.post("/api/models/stacking/explain",
                           content=_bytes(STACKING / "scenes" / "case2.json")).json()
    assert feasible["text"] == ["  a grouping exists; nothing to explain"]


def test_groupings_come_in_pages_in_the_documented_order(client: Any) -> None:
    model = kf.load_model(ROOT / "models" / "stacking.json")
    scene_path = STACKING / "scenes" / "two_pairs.json"
    every = [json.loads(json.dumps(s.to_dict()))
             for s in kf.enumerate_groupings(model, _scene(scene_path))]
    assert len(every) == 2
    first = client.post("/api/models/stacking/groupings?limit=1", content=_bytes(scene_path)).json()
    assert (first["groupings"], first["complete"], first["next"]) == (every[:1], False, 1)
    second = client.post("/api/models/stacking/groupings?limit=1&offset=1",
                         content=_bytes(scene_path)).json()
    assert (second["groupings"], second["complete"], second["next"]) == (every[1:], True, None)


def test_plausible_groupings_carry_their_plausibility(client: Any) -> None:
    model = kf.load_model(ROOT / "models" / "serving.json")
    scene_path = SERVING / "scenes" / "scene1.json"
    document = client.post("/api/models/serving/groupings?plausible=true&limit=1000",
                           content=_bytes(scene_path)).json()
    expected = kf.plausible_groupings(model, _scene(scene_path))
    assert [g["assignment"] for g in document["groupings"]] == [s.assignment for s in expected]
    assert [g["plausibility"] for g in document["groupings"]] == [
        s.plausibility.to_dict() for s in expected if s.plausibility is not None]
    solved = client.post("/api/models/serving/solve?plausibility=true",
                         content=_bytes(scene_path)).json()
    assert solved["solution"]["plausibility"]["accepting"] == \
        solved["solution"]["plausibility"]["readings"]


def test_repetitions(client: Any) -> None:
    model = kf.load_model(ROOT / "models" / "stacking.json")
    scene_path = STACKING / "scenes" / "two_pairs.json"
    document = client.post("/api/models/stacking/repetitions", content=_bytes(scene_path)).json()
    assert document["plan"] == json.loads(json.dumps(
        kf.plan_repetitions(model, _scene(scene_path)).to_dict()))


# ---------------------------------------------------------------------------- asking

def test_questions_and_an_answer_make_a_new_version(client: Any) -> None:
    model = kf.load_model(ROOT / "models" / "serving.json")
    listed = client.get("/api/models/serving/questions").json()
    assert listed["questions"] == [q.to_dict() for q in kf.questions(model)]
    scene_path = SERVING / "scenes" / "scene1.json"
    about_scene = client.post("/api/models/serving/questions", content=_bytes(scene_path)).json()
    expected = kf.questions(model, scene=_scene(scene_path))
    assert about_scene["questions"] == [q.to_dict() for q in expected]
    demonstrations = client.post("/api/models/serving/questions",
                                 content=_bytes(SERVING / "demonstrations.json")).json()
    assert demonstrations["questions"] == [
        q.to_dict() for q in kf.questions(model, kf.load_demonstrations(SERVING / "demonstrations.json"))]
    question = listed["questions"][0]
    answered = client.post("/api/models/serving-asked/answers", json={"question": question,
                                                                      "answer": "no"})
    assert answered.status_code == 404  # no such model: answers go to the model asked
    before = client.get("/api/models/serving").json()["newest"]
    answered = client.post("/api/models/serving/answers", json={"question": question, "answer": "no"})
    assert answered.status_code == 201, answered.text
    document = answered.json()
    assert document["version"] == before + 1 and document["kept"] is False
    assert question["about"] not in document["doubtful"]
    stored = kf.model_from_dict(client.get(f"/api/models/serving/versions/{document['version']}").json())
    assert model_text(stored) == model_text(model.answered(kf.questions(model)[0], False))
    broken = client.post("/api/models/serving/answers",
                         json={"question": {"about": question["about"]}, "answer": "no"})
    assert broken.status_code == 400 and "question" in broken.json()["error"]["place"]["parts"]
    again = client.post("/api/models/serving/answers", json={"question": question, "answer": "no"})
    assert again.status_code == 400 and "no open doubt" in again.json()["error"]["message"]


# ---------------------------------------------------------------------------- bad requests

def test_a_bad_scene_gets_the_schema_error_and_its_place(client: Any) -> None:
    scene = json.loads(_bytes(STACKING / "scenes" / "case2.json"))
    del scene["objects"][1]["pose"]
    answer = client.post("/api/models/stacking/solve", json=scene)
    assert answer.status_code == 400
    error = answer.json()["error"]
    assert error["type"] == "BadRequest" and "must contain ['pose']" in error["message"]
    assert error["place"]["parts"] == ["objects", "1"]


_CASES = [(base, edit) for base, edit, _ in
          test_schemas.MUTATIONS + test_schemas.LOADER_ONLY + test_schemas.VALID_VARIANTS]


@pytest.mark.parametrize("base, edit", _CASES)
def test_the_compiled_schema_judges_as_jsonschema_does(base: str, edit: Any) -> None:
    kind, document = test_schemas.edited(base, edit)
    reference = test_schemas.schema_errors(kind, document) == []
    try:
        checked(document, kind)
        compiled = True
    except KfsemError:
        compiled = False
    assert compiled == reference


def test_what_only_the_loader_checks_is_refused_with_its_message(client: Any) -> None:
    scene = json.loads(_bytes(STACKING / "scenes" / "case2.json"))
    scene["objects"][1]["id"] = scene["objects"][0]["id"]  # ids must be unique
    answer = client.post("/api/models/stacking/solve", json=scene)
    assert answer.status_code == 400
    assert answer.json()["error"]["type"] in ("InputFormatError", "SceneError")
    assert scene["objects"][0]["id"] in answer.json()["error"]["message"]


@pytest.mark.parametrize("url, body, status, words", [
    ("/api/models/stacking/solve", b"{not json", 400, "not valid JSON"),
    ("/api/models/stacking/solve", b"", 400, "needs a request body"),
    ("/api/models/stacking/solve?time_limit=-1", b"{}", 400, "time_limit"),
    ("/api/models/stacking/solve?colour=red", b"{}", 400, "no query parameter colour"),
    ("/api/models/stacking/groupings?limit=0", b"{}", 400, "limit"),
    ("/api/models/stacking/groupings?limit=1&limit=2", b"{}", 400, "limit given more than once"),
    ("/api/models/stacking/solve?version=7", None, 404, "model 'stacking' has no version 7"),
    ("/api/models/absent/solve", None, 404, "there is no model named 'absent'"),
    ("/api/models/.hidden/solve", None, 400, "no model name the store takes"),
    ("/api/models/stacking/answers", b'{"answer": "maybe"}', 400, "\"yes\" | \"no\""),
    ("/api/validate", b'{"format": "kfsem.recipe/1"}', 400, "does not read"),
    ("/api/nowhere", b"{}", 404, "no such route"),
])
def test_bad_requests_get_a_4xx_with_the_message(client: Any, url: str, body: bytes | None,
                                                 status: int, words: str) -> None:
    content = _bytes(STACKING / "scenes" / "case2.json") if body is None else body
    answer = client.post(url, content=content)
    assert answer.status_code == status, answer.text
    assert words in answer.json()["error"]["message"]
    assert "/tmp" not in answer.text and "serving" not in answer.text  # no folder, no models


def test_an_unknown_model_is_a_404_naming_neither_the_folder_nor_the_other_models(
        client: Any, store: Path) -> None:
    for url in ("/api/models/absent", "/api/models/absent/scene", "/api/models/absent/report"):
        answer = client.get(url)
        assert answer.status_code == 404, url
        assert answer.json()["error"]["type"] == "MissingModelError"
        assert str(store) not in answer.text and "stacking" not in answer.text


def test_an_unknown_solution_is_said_in_words_not_as_an_empty_target_list() -> None:
    model = kf.load_model(ROOT / "models" / "stacking.json")
    unknown = kf.results.Solution(kf.SolveStatus.UNKNOWN)
    assert _solution_text(unknown, model, _scene(STACKING / "scenes" / "case2.json"), None) == [
        "  no answer: the time limit came before a grouping was found or ruled out"]


def test_a_method_a_route_does_not_take_is_a_405_naming_those_it_does(client: Any) -> None:
    answer = client.delete("/api/models/stacking/solve")
    assert answer.status_code == 405 and answer.headers["allow"] == "POST"
    assert answer.json()["error"]["type"] == "MethodNotAllowed"
    both = client.delete("/api/models/stacking/questions")
    assert both.status_code == 405 and both.headers["allow"] == "GET, HEAD, POST"


def test_a_format_that_is_no_string_is_refused_not_a_crash(client: Any) -> None:
    """Found by schemathesis: {"format": {}} made validate look a dict up in a dict (500)."""
    answer = client.post("/api/validate", json={"format": {}, "nodes": []})
    assert answer.status_code == 400 and "does not read" in answer.json()["error"]["message"]


def test_validate_says_what_a_document_holds(client: Any) -> None:
    document = client.post("/api/validate", content=_bytes(STACKING / "demonstrations.json")).json()
    assert document["valid"] and document["format"] == "kfsem.demonstrations/1"
    assert document["summary"].startswith("3 demonstrations")


def test_one_bad_request_among_good_ones_affects_none_of_them(client: Any) -> None:
    scene = _bytes(STACKING / "scenes" / "case2.json")
    answers: dict[int, Any] = {}

    def post(k: int) -> None:
        answers[k] = client.post("/api/models/stacking/solve", content=b"[1, 2" if k == 3 else scene)

    threads = [threading.Thread(target=post, args=(k,)) for k in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert answers[3].status_code == 400
    good = [answers[k].json()["solution"] for k in range(8) if k != 3]
    assert all(s == good[0] for s in good) and good[0]["feasible"]


# ---------------------------------------------------------------------------- limits

def test_the_body_size_limit_and_the_token(tmp_path: Path) -> None:
    app = create_app(Settings(store=tmp_path, workers=1, token="s3cret", max_body=1000))
    with TestClient(app) as client:
        refused = client.get("/api/health")
        assert refused.status_code == 401 and "Bearer" in refused.json()["error"]["message"]
        assert client.get("/api/health", headers={"Authorization": "Bearer wrong"}).status_code == 401
        good = {"Authorization": "Bearer s3cret"}
        assert client.get("/api/health", headers=good).status_code == 200
        page = client.get("/")
        assert page.status_code == 200  # the console's page holds no data
        assert "script-src 'self'" in page.headers["content-security-policy"]
        assert client.get("/console/console.js").headers["x-content-type-options"] == "nosniff"
        assert client.get("/console/../app.py").status_code == 404
        big = client.post("/api/validate", content=b" " * 2000, headers=good)
        assert big.status_code == 413 and "at most 1000 bytes" in big.json()["error"]["message"]

        def chunks() -> Any:  # no Content-Length: counted as it arrives
            for _ in range(5):
                yield b" " * 400
        streamed = client.post("/api/validate", content=chunks(), headers=good)
        assert streamed.status_code == 413


def test_a_request_cut_at_its_time_limit_answers_unknown_and_the_next_one_is_served(
        tmp_path: Path) -> None:
    app = create_app(Settings(store=tmp_path, workers=1, time_limit=30.0, grace=0.0))
    with TestClient(app) as client:
        cut = client.post("/api/models/m/learn?time_limit=0.001",
                          content=_bytes(SERVING / "demonstrations.json"))
        assert cut.status_code == 200
        assert cut.json()["status"] == "unknown" and "time limit" in cut.json()["message"]
        assert kf.ModelStore(tmp_path).names() == []  # nothing half-saved
        # the worker that was cut is replaced: the next requests are served
        put = client.post("/api/models/stacking", content=_bytes(ROOT / "models" / "stacking.json"))
        assert put.status_code == 201
        solved = client.post("/api/models/stacking/solve",
                             content=_bytes(STACKING / "scenes" / "case2.json")).json()
        assert solved["solution"]["status"] == "feasible"
        cut = client.post("/api/models/stacking/solve?time_limit=0.001",
                          content=_bytes(STACKING / "scenes" / "case2.json")).json()
        assert cut["solution"]["status"] == "unknown" and cut["ros"] is None
        assert cut["version"] == 1  # the version it was for, though it named none


def test_waiting_for_a_worker_counts_against_the_time_limit_and_the_queue_is_bounded(
        tmp_path: Path) -> None:
    document = _bytes(STACKING / "scenes" / "case2.json")

    async def scenario() -> tuple[bool, Any, Any]:
        pool = WorkerPool(1, waiting=1)
        await pool.start()
        try:
            held = await pool._acquire(1.0)  # the only worker, busy elsewhere
            assert held is not None
            waiting = asyncio.ensure_future(pool.run(Request("validate", str(tmp_path),
                                                             body=document), 0.5, 0.0))
            await asyncio.sleep(0.1)
            full = pool.full
            cut = await waiting  # no worker came free within its 0.5 s
            pool._release(held)
            served = await pool.run(Request("validate", str(tmp_path), body=document), 30, 0)
            return full, cut, served
        finally:
            pool.close()

    full, cut, served = asyncio.run(scenario())
    assert full and cut == Cut("time limit")
    assert isinstance(served, Response) and served.status == 200


def test_a_bug_in_a_worker_is_a_500_saying_so_and_the_worker_goes_on(tmp_path: Path) -> None:
    async def scenario() -> tuple[Any, Any]:
        pool = WorkerPool(1)
        await pool.start()
        try:
            broken = await pool.run(Request("no such operation", str(tmp_path)), 30, 0)
            served = await pool.run(Request("validate", str(tmp_path),
                                            body=_bytes(STACKING / "scenes" / "case2.json")), 30, 0)
            return broken, served
        finally:
            pool.close()

    broken, served = asyncio.run(scenario())
    assert isinstance(broken, Response) and broken.status == 500
    assert broken.document["error"]["message"].startswith("internal error (KeyError")
    assert isinstance(served, Response) and served.status == 200


def test_the_listening_socket_is_tcp_by_name_so_answers_are_not_delayed() -> None:
    """asyncio sets TCP_NODELAY only on sockets made with IPPROTO_TCP: with protocol 0
    every answer on a kept-alive connection waited about 40 ms (Nagle, delayed ACK)."""
    sock = _listening("127.0.0.1", 0)
    try:
        assert sock.proto == socket.IPPROTO_TCP
    finally:
        sock.close()


# ---------------------------------------------------------------------------- OpenAPI

def _refs(value: Any) -> list[str]:
    if isinstance(value, dict):
        own = [value["$ref"]] if "$ref" in value else []
        return own + [r for v in value.values() for r in _refs(v)]
    if isinstance(value, list):
        return [r for v in value for r in _refs(v)]
    return []


def _resolve(document: dict, pointer: str) -> Any:
    node: Any = document
    for part in pointer.removeprefix("#/").split("/"):
        node = node[part.replace("~1", "/").replace("~0", "~")]
    return node


def test_the_openapi_document_lists_every_route_and_its_references_resolve(client: Any) -> None:
    document = client.get("/api/openapi.json").json()
    assert document["openapi"].startswith("3.1")
    listed = {(method.upper(), path) for path, entry in document["paths"].items() for method in entry}
    assert listed == {(r.method, r.path) for r in ROUTES}
    for name in schemas.NAMES:  # the shipped schemas, whole
        shipped = schemas.schema(name)
        assert document["components"]["schemas"][name]["title"] == shipped["title"]
    for ref in _refs(document):
        assert ref.startswith("#/"), ref
        _resolve(document, ref)
    # a shipped scene validates against the scene schema as the document holds it
    scene_schema = dict(document["components"]["schemas"]["scene"])
    registry_document = {**document, **scene_schema}
    jsonschema.validate(json.loads(_bytes(STACKING / "scenes" / "case2.json")), registry_document)


# ---------------------------------------------------------------------------- the command

def test_kfsem_serve_refuses_another_address_without_a_token(tmp_path: Path) -> None:
    environment = {k: v for k, v in os.environ.items() if k != "KFSEM_TOKEN"}
    done = subprocess.run([*KFSEM, "serve", "--store", str(tmp_path), "--host", "0.0.0.0"],
                          capture_output=True, text=True, timeout=60, env=environment)
    assert done.returncode == 2
    assert "give a token" in done.stderr and "Traceback" not in done.stderr


def test_kfsem_serve_serves_over_http_with_a_token(tmp_path: Path) -> None:
    with running_server(tmp_path, "--workers", "1", "--token", "t0k") as url:
        request = urllib.request.Request(f"{url}/api/models/stacking", method="POST",
                                         data=_bytes(ROOT / "models" / "stacking.json"),
                                         headers={"Authorization": "Bearer t0k"})
        with urllib.request.urlopen(request, timeout=60) as answer:
            assert answer.status == 201 and json.load(answer)["version"] == 1
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(f"{url}/api/models", timeout=60)
        assert refused.value.code == 401
        refused.value.close()
        with urllib.request.urlopen(f"{url}/", timeout=60) as page:
            assert b"<html" in page.read().lower()


def test_kfsem_serve_stops_on_sigterm_and_its_workers_with_it(tmp_path: Path) -> None:
    process = subprocess.Popen([*KFSEM, "serve", "--store", str(tmp_path), "--port", "0",
                                "--workers", "2"], stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout is not None
        assert "listening on http://127.0.0.1:" in process.stdout.readline()
        workers = psutil.Process(process.pid).children(recursive=True)
        assert len([w for w in workers if "multiprocessing" in " ".join(w.cmdline())]) >= 2
        process.send_signal(signal.SIGTERM)
        # uvicorn shuts down gracefully, then ends by the signal it was sent
        assert process.wait(timeout=30) in (0, -signal.SIGTERM)
        _, alive = psutil.wait_procs(workers, timeout=10)
        assert alive == []
    finally:
        process.kill()
        process.wait()
        if process.stdout is not None:
            process.stdout.close()


def test_kfsem_serve_without_the_serve_extra_says_what_to_install(tmp_path: Path) -> None:
    code = ("import sys; sys.modules['uvicorn'] = None; from kfsem_csp.cli import main; "
            f"sys.exit(main(['serve', '--store', {str(tmp_path)!r}]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "pip install 'kfsem-csp[serve]'" in done.stderr and "Traceback" not in done.stderr
