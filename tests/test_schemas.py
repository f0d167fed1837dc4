"""The JSON Schemas shipped in kfsem_csp/schemas agree with the loaders.

Every bundled demonstrations, scene and model file validates against its schema, and so does
the solution JSON of every bundled scene. Targeted mutations of bundled files fail BOTH the
schema and the loader; documents the loader accepts (the bundled files and valid variants)
the schema accepts too. The rules only the loader checks are listed in LOADER_ONLY: those
mutations fail the loader while the schema, which cannot express them, accepts them
(docs/formats.md, "JSON Schemas").
"""

from __future__ import annotations

import copy
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from jsonschema import Draft202012Validator

import kfsem_csp as kf
from kfsem_csp import schemas
from kfsem_csp.errors import KfsemError

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("figure2", "serving", "sorting", "stacking")
LOADERS: dict[str, Callable[[Any], Any]] = {
    "demonstrations": kf.demonstrations_from_dict,
    "scene": kf.scene_from_dict,
    "model": kf.model_from_dict,
}
#: Bundled documents the mutations start from: name -> (schema, file).
BASES = {
    "demos": ("demonstrations", "instances/stacking/demonstrations.json"),
    "fruit demos": ("demonstrations", "instances/serving/demonstrations.json"),  # no held
    "scene": ("scene", "instances/serving/scenes/scene1.json"),  # O4 has no extent
    "model": ("model", "models/stacking.json"),
    "serving model": ("model", "models/serving.json"),  # situational groups
    "sorting model": ("model", "models/sorting.json"),  # linear, same_object
}


def _read(relative: str) -> Any:
    return json.loads((ROOT / relative).read_text(encoding="utf-8"))


_DOCUMENTS = {name: _read(file) for name, (_, file) in BASES.items()}
_VALIDATORS = {name: Draft202012Validator(schemas.schema(name)) for name in schemas.NAMES}


def bundled(kind: str) -> list[Path]:
    pattern = {"demonstrations": "instances/*/demonstrations.json",
               "scene": "instances/*/scenes/*.json", "model": "models/*.json"}[kind]
    return sorted(ROOT.glob(pattern))


def schema_errors(kind: str, document: Any) -> list[str]:
    return [f"{'/'.join(map(str, e.absolute_path))}: {e.message}"
            for e in _VALIDATORS[kind].iter_errors(document)]


def loader_error(kind: str, document: Any) -> str | None:
    try:
        LOADERS[kind](document)
    except KfsemError as error:
        return str(error)
    return None


# ---- editing documents --------------------------------------------------------------------

Path_ = tuple


def _at(document: Any, path: Path_) -> Any:
    for step in path:
        document = document[step]
    return document


def put(path: Path_, value: Any) -> Callable[[Any], None]:
    """Set the value at ``path`` (keys and list indices)."""
    def edit(document: Any) -> None:
        _at(document, path[:-1])[path[-1]] = copy.deepcopy(value)
    return edit


def drop(path: Path_) -> Callable[[Any], None]:
    def edit(document: Any) -> None:
        del _at(document, path[:-1])[path[-1]]
    return edit


def both(*edits: Callable[[Any], None]) -> Callable[[Any], None]:
    def edit(document: Any) -> None:
        for one in edits:
            one(document)
    return edit


def edited(base: str, edit: Callable[[Any], None]) -> tuple[str, Any]:
    kind, _ = BASES[base]
    document = copy.deepcopy(_DOCUMENTS[base])
    edit(document)
    return kind, document


KF = ("demonstrations", 0, "keyframes", 0)  # the first keyframe of the first demonstration
OBJ = (*KF, "objects", 0)  # its first object
SOBJ = ("objects", 0)  # the first object of the scene (has an extent)
NO_EXTENT = ("objects", 1)  # a lemon without extent
C2 = ("nodes", 1)  # a grasp keyframe group, frame object
CONFIG = ("graph", "config")


def add_node(node: dict) -> Callable[[Any], None]:
    return lambda document: document["nodes"].append(copy.deepcopy(node))


def add_edge(edge: dict) -> Callable[[Any], None]:
    return lambda document: document["edges"].append(copy.deepcopy(edge))


POSE = {"position": [0.0, 0.0, 0.3], "orientation": [1.0, 0.0, 0.0, 0.0],
        "position_std": [0.0, 0.0, 0.0], "angular_std_deg": 0.0}
BASE_NODE = {"id": "c4", "kind": "keyframe", "order": 4, "action": "release",
             "gripper": "open", "frame": "base", "pose": POSE,
             "effect": {"grasp": "on the table"}, "unary": {}, "evidence": {}}
CHANGE_NODE = {**BASE_NODE, "action": "change", "frame": "object",
               "effect": {"changed": ["color"]}}
ORDER_EDGE = {"source": "c2", "target": "c3", "key": "order:c2-c3:size", "kind": "order",
              "attribute": "size", "larger": True, "margin": 0.002, "evidence": {}}


def reorder(path: Path_) -> Callable[[Any], None]:
    return lambda document: _at(document, path).reverse()


def negate_quaternion(path: Path_) -> Callable[[Any], None]:
    def edit(document: Any) -> None:
        q = _at(document, path)
        for axis in q:
            q[axis] = -q[axis]
    return edit


def every_keyframe(edit_of: Callable[[Path_], Callable[[Any], None]], index: int = 0
                   ) -> Callable[[Any], None]:
    """Edit one object (``index`` in the first keyframe) in every keyframe of demonstration 1."""
    def edit(document: Any) -> None:
        keyframes = document["demonstrations"][0]["keyframes"]
        chosen = keyframes[0]["objects"][index]["id"]
        for k, frame in enumerate(keyframes):
            i = next(i for i, o in enumerate(frame["objects"]) if o["id"] == chosen)
            edit_of(("demonstrations", 0, "keyframes", k, "objects", i))(document)
    return edit


# ---- the schema files ---------------------------------------------------------------------

def _without_description(node: Any, where: str, definitions: dict) -> list[str]:
    """Properties without a description (their own or their $ref's), outside if/then/else."""
    missing = []
    if isinstance(node, dict):
        for name, sub in node.get("properties", {}).items():
            target = definitions.get(sub.get("$ref", "").removeprefix("#/$defs/"), {})
            if "description" not in sub and "description" not in target:
                missing.append(f"{where}/{name}")
        for key, sub in node.items():
            if key not in ("if", "then", "else", "allOf"):
                missing += _without_description(sub, f"{where}/{key}", definitions)
    elif isinstance(node, list):
        for i, sub in enumerate(node):
            missing += _without_description(sub, f"{where}[{i}]", definitions)
    return missing


@pytest.mark.parametrize("name", schemas.NAMES)
def test_each_schema_is_a_described_draft_2020_12_schema(name):
    schema = schemas.schema(name)
    Draft202012Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["$id"] == f"urn:kfsem-csp:schema:{name}:1"
    assert schema["title"] and len(schema["description"]) > 100
    assert _without_description(schema, name, schema["$defs"]) == []


def test_the_helper_finds_the_schemas_by_name_and_by_format():
    assert schemas.path("scene").name == "scene.schema.json"
    assert schemas.schema("kfsem.model/1") == schemas.schema("model")
    assert schemas.schema("scene") is not schemas.schema("scene")  # a new dictionary each time
    for fmt, name in schemas.FORMATS.items():
        assert schemas.schema(name)["properties"]["format"]["const"] == fmt
    with pytest.raises(KfsemError, match="no JSON Schema named 'robot'; the schemas are"):
        schemas.path("robot")


def test_the_schemas_ship_as_package_data():
    """A non-editable install has them only if pyproject.toml lists them."""
    text = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'^"kfsem_csp\.schemas" = \["\*\.schema\.json"\]', text, re.M)
    shipped = sorted(p.name for p in (ROOT / "src/kfsem_csp/schemas").glob("*.schema.json"))
    assert shipped == sorted(f"{name}.schema.json" for name in schemas.NAMES)
    assert "jsonschema" not in text.split("[project.optional-dependencies]")[0]  # tests only


def test_the_schema_limits_are_the_loaders():
    from kfsem_csp.io.inputs import (
        CONTINUOUS_LIMIT,
        COORDINATE_LIMIT,
        DISCRETE_INTEGER_LIMIT,
        QUATERNION_TOLERANCE,
    )

    for name in ("demonstrations", "scene"):
        definitions = schemas.schema(name)["$defs"]
        assert definitions["coordinate"]["maximum"] == COORDINATE_LIMIT
        assert definitions["coordinate"]["minimum"] == -COORDINATE_LIMIT
        assert definitions["quaternion_component"]["maximum"] == 1 + QUATERNION_TOLERANCE
        integer, number = definitions["attribute_value"]["anyOf"][1:]
        assert (integer["maximum"], number["maximum"]) == (DISCRETE_INTEGER_LIMIT,
                                                         CONTINUOUS_LIMIT)
        extent = definitions["object"]["properties"]["extent"]["properties"]["x"]
        assert (extent["exclusiveMinimum"], extent["maximum"]) == (0, COORDINATE_LIMIT)


def test_the_kinds_in_the_model_schema_are_the_registered_ones():
    from kfsem_csp.model.constraints import domain_kinds, edge_kinds

    definitions = schemas.schema("model")["$defs"]
    assert sorted(definitions["edge"]["properties"]["kind"]["enum"]) == sorted(edge_kinds())
    assert sorted(definitions["domain"]["properties"]["kind"]["enum"]) == sorted(domain_kinds())
    settings = {name.removeprefix("setting_") for name in definitions
                if name.startswith("setting_")}
    assert settings | {"attributes"} == set(kf.LearningConfig().to_dict()) | {"attributes"}
    overrides = definitions["graph"]["properties"]["config"]["properties"]["attributes"]
    assert tuple(overrides["additionalProperties"]["properties"]) == \
        kf.LearningConfig.ATTRIBUTE_SETTINGS


def test_the_python_example_of_formats_md_runs(tmp_path, monkeypatch, capsys):
    text = (ROOT / "docs" / "formats.md").read_text(encoding="utf-8")
    (block,) = re.findall(r"```python\n(.*?)```", text.split("## JSON Schemas")[1], re.S)
    _, scene = edited("scene", put((*SOBJ, "extent", "x"), 0))
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "formats.md", "exec"), {"__name__": "__main__"})
    assert capsys.readouterr().out == \
        "$.objects[0].extent.x: 0 is less than or equal to the minimum of 0\n"


# ---- bundled files and solutions ----------------------------------------------------------

@pytest.mark.parametrize("kind, path", [(kind, path) for kind in LOADERS for path in bundled(kind)],
                         ids=lambda value: value if isinstance(value, str)
                         else str(value.relative_to(ROOT)))
def test_every_bundled_file_validates(kind, path):
    document = json.loads(path.read_text(encoding="utf-8"))
    assert loader_error(kind, document) is None
    assert schema_errors(kind, document) == []


def _solutions(model: kf.TaskModel, scene: kf.Scene) -> list[kf.results.Solution]:
    found = [kf.solve(model, scene)]
    if found[0].feasible:
        found.append(kf.solve(model, scene, objective=[kf.Travel(), kf.Weights({"O1": -1.0})]
                              if "O1" in scene.object_ids else kf.Travel()))
        found += list(kf.enumerate_groupings(model, scene, limit=3))
        found.append(kf.solve(model, scene, rules=kf.Rules(exclude=scene.object_ids)))
    return found


def test_the_solution_of_every_bundled_scene_validates(bundled_models, bundled_scene):
    statuses, kinds = set(), set()
    for task in TASKS:
        for path in sorted((ROOT / "instances" / task / "scenes").glob("*.json")):
            for solution in _solutions(bundled_models[task], bundled_scene(task, path.stem)):
                document = json.loads(json.dumps(solution.to_dict()))  # as written
                assert schema_errors("solution", document) == [], (task, path.stem)
                statuses.add(document["status"])
                if document["explanation"]:
                    kinds |= {c["kind"] for c in document["explanation"]["core"]}
    assert statuses == {"feasible", "infeasible"}
    assert {"rule", "unary", "equal", "relation"} <= kinds
    for status in kf.SolveStatus:
        if status is not kf.SolveStatus.INFEASIBLE:
            assert schema_errors("solution", kf.results.Solution(status).to_dict()) == []
    empty = kf.scene_from_dict({"format": "kfsem.scene/1", "objects": []})
    assert schema_errors("solution", kf.solve(bundled_models["stacking"], empty).to_dict()) == []


SOLUTION_MUTATIONS = [
    pytest.param(put(("feasible",), False), id="feasible disagrees with status"),
    pytest.param(drop(("cost",)), id="no cost"),
    pytest.param(put(("cost",), "0.1"), id="cost as text"),
    pytest.param(put(("status",), "optimal"), id="unknown status"),
    pytest.param(put(("targets", 0, "gripper"), "half"), id="gripper half"),
    pytest.param(put(("targets", 0, "pose", "orientation"), {"x": 0, "y": 0, "z": 1}),
                 id="quaternion of 3 numbers"),
    pytest.param(put(("assignment", "c2"), None), id="assigned nothing"),
    pytest.param(put(("comment",), "x"), id="unknown key"),
    pytest.param(put(("explanation",), {"status": "infeasible"}), id="explanation of a grouping"),
]


@pytest.mark.parametrize("edit", SOLUTION_MUTATIONS)
def test_mutated_solutions_fail_the_schema(bundled_models, bundled_scene, edit):
    document = kf.solve(bundled_models["stacking"], bundled_scene("stacking", "case2")).to_dict()
    assert schema_errors("solution", document) == []
    edit(document)
    assert schema_errors("solution", document) != []


def test_a_mutated_explanation_fails_the_schema(bundled_models, bundled_scene):
    document = kf.solve(bundled_models["stacking"], bundled_scene("stacking", "case1")).to_dict()
    for edit in (put(("explanation", "minimal"), "yes"), drop(("explanation", "closest")),
                 put(("explanation", "why", 0, "options", 0, "count"), -1),
                 put(("explanation", "core", 0, "groups"), [])):
        changed = copy.deepcopy(document)
        edit(changed)
        assert schema_errors("solution", changed) != []


# ---- mutations that fail both ---------------------------------------------------------------

_TRANSFORM = {"to": "world", "pose": {"position": {"x": 0.1, "y": 0, "z": 0.5},
                                      "orientation": {"x": 0, "y": 0, "z": 0.7071067811865476,
                                                      "w": 0.7071067811865476}}}

MUTATIONS = [
    # demonstrations
    ("demos", drop(("format",)), "missing format"),
    ("demos", put(("format",), "kfsem.scene/1"), "the scene format"),
    ("demos", put(("format",), "kfsem.demonstrations/2"), "another version"),
    ("demos", put(("colour",), "red"), "unknown top-level key"),
    ("demos", drop(("attributes",)), "no attribute declarations"),
    ("demos", put(("attributes",), {}), "empty attribute declarations"),
    ("demos", put(("attributes", "color"), "categorical"), "unknown attribute kind"),
    ("demos", put(("attributes", ""), "discrete"), "empty attribute name"),
    ("demos", put(("frame",), ""), "empty frame"),
    ("demos", put(("frame",), 3), "frame not a string"),
    ("demos", put(("demonstrations",), []), "no demonstrations"),
    ("demos", put(("demonstrations", 0, "notes"), "x"), "unknown demonstration key"),
    ("demos", put(("demonstrations", 0, "name"), ""), "empty name"),
    ("demos", put(("demonstrations", 0, "name"), True), "name true"),
    ("demos", put(("demonstrations", 0, "keyframes"), []), "no keyframes"),
    ("demos", drop((*KF, "gripper")), "keyframe without gripper"),
    ("demos", put((*KF, "gripper"), "half"), "gripper half"),
    ("demos", put((*KF, "gripper"), True), "gripper true"),
    ("demos", put((*KF, "time"), 0.5), "unknown keyframe key"),
    ("demos", put((*KF, "objects"), {}), "objects not a list"),
    ("demos", drop((*KF, "end_effector", "orientation", "w")), "quaternion of 3 numbers"),
    ("demos", put((*KF, "end_effector", "orientation", "v"), 0.0), "quaternion of 5 numbers"),
    ("demos", put((*KF, "end_effector", "orientation"), [0, 0, 0, 1]), "quaternion as a list"),
    ("demos", put((*KF, "end_effector", "orientation", "w"), 2.0), "quaternion component 2"),
    ("demos", put((*KF, "end_effector", "position", "x"), "0.5"), "coordinate as text"),
    ("demos", put((*KF, "end_effector", "position", "x"), True), "coordinate true"),
    ("demos", put((*KF, "end_effector", "position", "x"), 2e6), "coordinate beyond 10^6 m"),
    ("demos", drop((*OBJ, "pose")), "object without pose"),
    ("demos", put((*OBJ, "colour"), "red"), "unknown object key"),
    ("demos", put((*OBJ, "id"), ""), "empty id"),
    ("demos", put((*OBJ, "id"), True), "id true"),
    ("demos", put((*OBJ, "id"), 2 ** 60), "id beyond 2^53"),
    ("demos", put((*OBJ, "extent", "z"), 0), "zero extent"),
    ("demos", put((*OBJ, "extent", "x"), -0.04), "negative extent"),
    ("demos", put((*OBJ, "extent", "x"), 2e6), "extent beyond 10^6 m"),
    ("demos", drop((*OBJ, "extent", "y")), "extent of 2 numbers"),
    ("demos", put((*OBJ, "held"), "yes"), "held as text"),
    ("demos", put((*OBJ, "attributes"), []), "attributes a list"),
    ("demos", put((*OBJ, "attributes", "color"), None), "attribute null"),
    ("demos", put((*OBJ, "attributes", "color"), True), "attribute true"),
    ("demos", put((*OBJ, "attributes", "color"), ["red"]), "attribute a list"),
    ("demos", put((*OBJ, "attributes", "size"), 1e13 + 0.5), "continuous beyond 10^12"),
    ("demos", put((*OBJ, "attributes", "color"), 5e12 + 0.5),
     "a fraction beyond 10^12 for a discrete attribute"),
    ("fruit demos", every_keyframe(lambda o: put((*o, "attributes", "size"), 2e6), 1),
     "size standing for a missing extent beyond 10^6 m"),
    # scenes
    ("scene", drop(("format",)), "missing format"),
    ("scene", put(("format",), "kfsem.demonstrations/1"), "the demonstrations format"),
    ("scene", drop(("objects",)), "no objects key"),
    ("scene", put(("transform",), {"to": "world"}), "a transform without its pose"),
    ("scene", put(("transform",), {**_TRANSFORM, "from": "camera"}), "a transform's unknown key"),
    ("scene", put(("objects",), {"O1": {}}), "objects not a list"),
    ("scene", put(("attributes",), {"color": "discrete"}), "attributes declared in a scene"),
    ("scene", put(("frame",), None), "frame null"),
    ("scene", drop((*SOBJ, "pose")), "object without pose"),
    ("scene", drop((*SOBJ, "pose", "position")), "pose without position"),
    ("scene", put((*SOBJ, "pose", "position", "w"), 0.0), "position of 4 numbers"),
    ("scene", put((*SOBJ, "extent", "x"), -0.01), "negative extent"),
    ("scene", put((*SOBJ, "extent", "x"), "0.2"), "extent as text"),
    ("scene", put((*SOBJ, "id"), 1.5), "fractional id"),
    ("scene", put((*SOBJ, "held"), "no"), "held as text"),
    ("scene", put((*SOBJ, "attributes", ""), "x"), "empty attribute name"),
    ("scene", put((*SOBJ, "attributes", "color"), False), "attribute false"),
    ("scene", put((*SOBJ, "attributes", "color"), {"name": "brown"}), "attribute an object"),
    ("scene", put((*SOBJ, "attributes", "weight"), 2 ** 54), "integer beyond 2^53"),
    ("scene", put((*SOBJ, "attributes", "weight"), -2e12 - 0.5), "number beyond 10^12"),
    ("scene", put((*NO_EXTENT, "attributes", "size"), 2e6),
     "size standing for a missing extent beyond 10^6 m"),
    # models
    ("model", drop(("format",)), "missing format"),
    ("model", put(("format",), "kfsem.scene/1"), "the scene format"),
    ("model", put(("format",), "kfsem.model/2"), "another version"),
    ("model", put(("directed",), False), "not directed"),
    ("model", put(("multigraph",), 1), "multigraph 1"),
    ("model", put(("colour",), "red"), "unknown top-level key"),
    ("model", drop(("edges",)), "no edges key"),
    ("model", put(("nodes",), []), "no nodes"),
    ("model", drop(("graph", "config")), "graph without config"),
    ("model", put(("graph", "format_version"), 2), "format_version 2"),
    ("model", put(("graph", "frame"), ""), "empty frame"),
    ("model", put(("graph", "attributes", "color"), "categorical"), "unknown attribute kind"),
    ("model", put((*CONFIG, "w_min"), 0.02), "unknown setting"),
    ("model", put((*CONFIG, "range_rule"), "median"), "unknown range rule"),
    ("model", put((*CONFIG, "range_coverage"), 1.0), "range_coverage 1"),
    ("model", put((*CONFIG, "w_max"), -0.1), "negative setting"),
    ("model", put((*CONFIG, "agreement"), 1.5), "share above 1"),
    ("model", put((*CONFIG, "std_ddof"), 2), "std_ddof 2"),
    ("model", put((*CONFIG, "min_correlation_samples"), 2), "min_correlation_samples 2"),
    ("model", put((*CONFIG, "min_correlation_samples"), 3.5), "a fractional count"),
    ("model", put((*CONFIG, "regrasp"), "yes"), "setting not a bool"),
    ("model", put((*CONFIG, "w_max"), None), "null where infinity is not allowed"),
    ("model", put(("graph", "demonstrations", 0, "kept"), 0), "kept 0"),
    ("model", put(("graph", "demonstrations", 0, "note"), "x"), "unknown demonstration key"),
    ("model", put(("nodes", 0, "unary"), {}), "initial group with a domain"),
    ("model", put((*C2, "kind"), "robot"), "unknown node kind"),
    ("model", put((*C2, "kind"), "initial"), "two initial groups"),
    ("model", put((*C2, "order"), 0), "order 0"),
    ("model", put((*C2, "gripper"), "half"), "gripper half"),
    ("model", put((*C2, "action"), "push"), "unknown action"),
    ("model", put((*C2, "frame"), "world"), "unknown frame"),
    ("model", drop((*C2, "effect")), "keyframe group without effect"),
    ("model", put((*C2, "effect"), {"grasp": "holding"}), "wrong grasp effect"),
    ("model", put((*C2, "effect"), {"grasp": "on the table"}), "a release effect on a grasp"),
    ("model", put((*C2, "frame"), "base"), "base frame with a domain"),
    ("model", put((*C2, "pose", "orientation"), [1.0, 0.0, 0.0]), "quaternion of 3 numbers"),
    ("model", put((*C2, "pose", "orientation"), [3.0, 0.0, 0.0, 0.0]), "quaternion component 3"),
    ("model", put((*C2, "pose", "position"), {"x": 0, "y": 0, "z": 0}), "position an object"),
    ("model", put((*C2, "pose", "position_std"), [-0.1, 0.0, 0.0]), "negative spread"),
    ("model", put((*C2, "pose", "angular_std_deg"), 181), "angle beyond 180"),
    ("model", put((*C2, "unary", "shape", "value"), True), "discrete value true"),
    ("model", put((*C2, "unary", "shape", "values"), []), "no values seen"),
    ("model", put((*C2, "unary", "shape", "note"), "x"), "unknown domain key"),
    ("model", put((*C2, "unary", "shape", "kind"), "fuzzy"), "unknown domain kind"),
    ("model", put((*C2, "unary", "size", "std"), -1.0), "negative std"),
    ("model", drop((*C2, "unary", "size", "mean")), "range without mean"),
    ("model", put((*C2, "unary", "size", "low"), "0"), "low as text"),
    ("model", put(("edges", 0, "kind"), "near"), "unknown edge kind"),
    ("model", put(("edges", 0, "source"), "c1"), "an edge from c1"),
    ("model", put(("edges", 0, "chain"), ["c2"]), "chain of one"),
    ("model", drop(("edges", 0, "evidence")), "edge without evidence"),
    ("model", put(("edges", 0, "key"), "same:c2-c3"), "key of another kind"),
    ("model", put(("edges", 3, "attribute"), "color"), "identity edge with an attribute"),
    ("model", add_edge({**ORDER_EDGE, "larger": "yes"}), "order larger as text"),
    ("model", add_edge({**ORDER_EDGE, "margin": -0.1}), "negative margin"),
    ("sorting model", put(("edges", 3, "correlation"), 1.5), "correlation beyond 1"),
    ("sorting model", put(("edges", 3, "tolerance"), -0.01), "negative tolerance"),
    ("serving model", put(("nodes", 3, "relation"), "under"), "unknown situational relation"),
    ("serving model", put(("nodes", 3, "action"), "grasp"), "situational group with an action"),
    ("serving model", put(("edges", 0, "relation"), "under"), "unknown edge relation"),
]


@pytest.mark.parametrize("base, edit", [pytest.param(b, e, id=f"{b}: {label}")
                                        for b, e, label in MUTATIONS])
def test_a_mutated_file_fails_both_the_schema_and_the_loader(base, edit):
    kind, document = edited(base, edit)
    assert loader_error(kind, document) is not None, "the loader accepts it"
    assert schema_errors(kind, document) != [], "the schema accepts it"


# ---- rules only the loader checks ----------------------------------------------------------

# JSON Schema cannot express these (docs/formats.md, "JSON Schemas"): the length of a
# quaternion, uniqueness of ids and names, references between fields (declared attributes
# and their kinds, the same objects in every keyframe, group orders and edge keys, chains,
# anchors), low <= high, a float that is a whole number where the loader wants an integer
# (JSON Schema counts 1.0 as an integer), the 2^53 limit on integers used as numbers in a
# model (1e20 is a float the loader accepts), NaN (not JSON, but a Python dict may hold it)
# and unpaired surrogates. These mutations fail the loader, and the schema accepts them.
LOADER_ONLY = [
    ("demos", put((*KF, "end_effector", "orientation"), {"x": 0, "y": 0, "z": 0, "w": 0.5}),
     "quaternion of length 0.5"),
    ("demos", put((*KF, "end_effector", "orientation"), {"x": 0, "y": 0, "z": 0, "w": 0}),
     "zero quaternion"),
    ("demos", lambda d: _at(d, (*KF, "objects")).append(copy.deepcopy(_at(d, OBJ))),
     "an id twice in one keyframe"),
    ("demos", lambda d: _at(d, (*KF, "objects")).pop(), "keyframes with different objects"),
    ("demos", put(("demonstrations", 1, "name"), "demo 1: red cube on red cylinder"),
     "a name twice"),
    ("demos", put((*OBJ, "attributes", "weight"), 0.2), "an undeclared attribute"),
    ("demos", put((*OBJ, "attributes", "size"), "small"), "text for a continuous attribute"),
    ("demos", put((*OBJ, "attributes", "color"), 0.5), "a fraction for a discrete attribute"),
    ("demos", put((*OBJ, "attributes", "size"), 1e13), "1e13, a float beyond 10^12"),
    ("demos", put(("demonstrations", 0, "name"), 1.0), "a name 1.0"),
    ("demos", put((*OBJ, "id"), "\ud800"), "an unpaired surrogate"),
    ("demos", put((*KF, "end_effector", "position", "x"), float("nan")), "NaN"),
    ("scene", put((*SOBJ, "pose", "orientation"), {"x": 0.6, "y": 0, "z": 0, "w": 0.6}),
     "quaternion of length 0.85"),
    ("scene", put(("objects", 1, "id"), "O2"), "an id twice"),
    ("scene", both(put(("objects", 0, "id"), 7), put(("objects", 1, "id"), "7")),
     "7 and \"7\", the same id"),
    ("scene", put((*SOBJ, "id"), 3.0), "an id 3.0"),
    ("scene", put((*SOBJ, "attributes", "weight"), 1e13), "1e13, a float beyond 10^12"),
    ("scene", put(("frame",), "\udcff"), "an unpaired surrogate"),
    ("model", put((*C2, "pose", "orientation"), [0.5, 0.0, 0.0, 0.0]),
     "quaternion of length 0.5"),
    ("model", put(("nodes", 2, "id"), "c2"), "a group id twice"),
    ("model", both(put(("nodes", 2, "id"), "c9"), put(("nodes", 2, "order"), 9)),
     "a gap in the orders"),
    ("model", put((*C2, "id"), "c3"), "an id that is not c<order>"),
    ("model", put(("edges", 0, "key"), "equal:c2-c4:color"), "a key its fields do not give"),
    ("model", put(("edges", 1), copy.deepcopy(_DOCUMENTS["model"]["edges"][0])),
     "an edge key twice"),
    ("model", both(put(("edges", 3, "source"), "c3"), put(("edges", 3, "target"), "c2"),
                   put(("edges", 3, "key"), "distinct:c3-c2")), "an edge running backwards"),
    ("model", put(("edges", 3, "target"), "c2"), "an edge from a group to itself"),
    ("model", put(("edges", 3, "target"), "c7"), "an edge to a group that does not exist"),
    ("model", add_edge({"source": "c2", "target": "c3", "key": "same:c2-c3",
                        "kind": "same_object", "evidence": {}}), "same and distinct objects"),
    ("model", put(("edges", 0, "chain"), ["c3", "c2"]), "a chain out of order"),
    ("model", put(("edges", 0, "attribute"), "size"), "equal on a continuous attribute"),
    ("model", put((*C2, "unary", "size", "low"), 1.0), "a range with low > high"),
    ("model", put((*C2, "unary", "weight"), {"kind": "discrete", "value": 1, "values": [1]}),
     "a domain on an undeclared attribute"),
    ("model", put((*C2, "unary", "size"), {"kind": "discrete", "value": 1, "values": [1]}),
     "a discrete domain on a continuous attribute"),
    ("model", put((*C2, "unary", "shape", "value"), 1.0), "a discrete value 1.0"),
    ("model", put((*C2, "pose", "position"), [2 ** 60, 0, 0]), "an integer beyond 2^53"),
    ("model", put(("graph", "format_version"), 1.0), "format_version 1.0"),
    ("model", add_node({**CHANGE_NODE, "effect": {"changed": ["weight"]}}),
     "a change of an undeclared attribute"),
    ("model", add_edge({**ORDER_EDGE, "attribute": "color", "key": "order:c2-c3:color"}),
     "an order on a discrete attribute"),
    ("model", put((*C2, "evidence", "deep"), json.loads("[" * 40 + "]" * 40)),
     "nesting deeper than 32"),
    ("serving model", put(("nodes", 3, "anchor"), "c5"), "an anchor that is no keyframe group"),
    ("serving model", drop(("edges", 0)), "a situational group without its relation edge"),
]


@pytest.mark.parametrize("base, edit", [pytest.param(b, e, id=f"{b}: {label}")
                                        for b, e, label in LOADER_ONLY])
def test_a_rule_only_the_loader_checks(base, edit):
    kind, document = edited(base, edit)
    assert loader_error(kind, document) is not None, "the loader accepts it"
    assert schema_errors(kind, document) == [], "the schema checks it: move it to MUTATIONS"


# ---- what the loader accepts, the schema accepts ---------------------------------------------

VALID_VARIANTS = [
    ("scene", put(("transform",), _TRANSFORM), "a transform to the model's frame"),
    ("demos", drop(("frame",)), "frame omitted"),
    ("demos", put(("frame",), "mocap"), "another frame"),
    ("demos", drop(("demonstrations", 0, "name")), "name omitted"),
    ("demos", put(("demonstrations", 0, "name"), 7), "integer name"),
    ("demos", every_keyframe(lambda o: drop((*o, "attributes"))), "attributes omitted"),
    ("demos", every_keyframe(lambda o: drop((*o, "attributes", "color"))), "one attribute omitted"),
    ("demos", every_keyframe(lambda o: put((*o, "id"), 12)), "integer ids"),
    ("demos", every_keyframe(lambda o: drop((*o, "extent"))), "extent omitted, size used"),
    ("demos", every_keyframe(lambda o: put((*o, "held"), None)), "held null"),
    ("demos", every_keyframe(lambda o: put((*o, "attributes", "color"), 3)), "integer value"),
    ("demos", every_keyframe(lambda o: put((*o, "attributes", "color"), "")), "empty value"),
    ("demos", negate_quaternion((*KF, "end_effector", "orientation")), "-q"),
    ("demos", put((*KF, "end_effector", "orientation"), {"x": 0, "y": 0, "z": 0, "w": 1.0009}),
     "quaternion length 1.0009"),
    ("demos", put((*KF, "end_effector", "position", "x"), -1e6), "coordinate -10^6"),
    ("demos", reorder((*KF, "objects")), "objects in another order"),
    ("demos", put(("attributes", "weight"), "continuous"), "a declared attribute never used"),
    ("fruit demos", every_keyframe(lambda o: put((*o, "attributes", "size"), -1), 1),
     "a negative size with no extent: the default cube"),
    ("scene", drop(("frame",)), "frame omitted"),
    ("scene", put(("objects",), []), "no objects"),
    ("scene", put((*SOBJ, "held"), True), "held true"),
    ("scene", put((*SOBJ, "id"), 42), "integer id"),
    ("scene", put((*SOBJ, "id"), -9007199254740991), "integer id -(2^53 - 1)"),
    ("scene", drop((*SOBJ, "attributes")), "attributes omitted"),
    ("scene", put((*SOBJ, "attributes", "weight"), 10 ** 13), "integer value beyond 10^12"),
    ("scene", put((*SOBJ, "attributes", "weight"), 1e12), "number 10^12"),
    ("scene", put((*SOBJ, "attributes", "size"), 2e6), "size 2e6 beside an extent"),
    ("scene", put((*NO_EXTENT, "attributes", "size"), "large"), "size as text, no extent"),
    ("scene", put((*SOBJ, "extent"), {"x": 1e6, "y": 1e-9, "z": 1}), "extent limits"),
    ("scene", reorder(("objects",)), "objects in another order"),
    ("model", drop((*CONFIG, "w_max")), "a setting omitted"),
    ("model", put((*CONFIG,), {}), "every setting omitted"),
    ("model", put((*CONFIG, "order_margin"), None), "order_margin off"),
    ("model", put((*CONFIG, "std_ddof"), 0), "std_ddof 0"),
    ("model", put((*CONFIG, "min_correlation_samples"), 5), "min_correlation_samples 5"),
    ("model", put(("graph", "demonstrations"), []), "no demonstrations listed"),
    ("model", reorder(("nodes",)), "nodes in another order"),
    ("model", put(("graph", "attributes", "weight"), "continuous"), "an unused attribute"),
    ("model", put((*C2, "pose", "position"), [1e20, 0, 0]), "a large float"),
    ("model", put((*C2, "unary", "shape", "value"), 4), "an integer discrete value"),
    ("model", put((*C2, "evidence"), {"anything": [None, True, {"x": 1.5}]}), "free evidence"),
    ("model", add_node(BASE_NODE), "a base-frame keyframe group"),
    ("model", add_node(CHANGE_NODE), "a change keyframe group"),
    ("model", add_edge(ORDER_EDGE), "an order constraint"),
    ("model", drop(("edges", 3)), "no identity edge"),
    ("serving model", put(("nodes", 3, "relation"), "on"), "situational relation kept"),
]


@pytest.mark.parametrize("base, edit", [pytest.param(b, e, id=f"{b}: {label}")
                                        for b, e, label in VALID_VARIANTS])
def test_what_the_loader_accepts_the_schema_accepts(base, edit):
    kind, document = edited(base, edit)
    assert loader_error(kind, document) is None
    assert schema_errors(kind, document) == []


# ---- a known disagreement ------------------------------------------------------------------

OVERRIDES = {"size": {"w_max": 0.03, "range_rule": "min_max", "order_margin": None}}


def test_per_attribute_overrides_are_in_the_schema():
    """docs/conventions.md: the model file keeps LearningConfig.attributes under config."""
    _, document = edited("model", put((*CONFIG, "attributes"), OVERRIDES))
    assert schema_errors("model", document) == []
    _, wrong = edited("model", put((*CONFIG, "attributes"), {"size": {"grasp_radius": 1}}))
    assert schema_errors("model", wrong) != []


def test_per_attribute_overrides_load():
    _, document = edited("model", put((*CONFIG, "attributes"), OVERRIDES))
    assert loader_error("model", document) is None
