"""A constraint kind defined here, and only here, works everywhere once registered.

``FarApart`` ("the target must stand at least d metres from the source") is written
against the kind protocol of ``kfsem_csp.model.constraints`` alone: no module of the
library knows it. Registered, it loads from a model file, compiles, solves, enumerates,
is judged by the checker and the candidate matrix, explains, is summarised and drawn,
and saves and loads back; unregistered, a file holding it is refused by name. This is
the recipe of ``docs/architecture.md`` ("how to add a constraint kind").
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from builders import scene, stacking_document, toy

from kfsem_csp import (
    ModelFileError,
    enumerate_groupings,
    explain,
    learn,
    learning_report,
    load_model,
    model_from_dict,
    plan_repetitions,
    precision,
    save_model,
    scene_from_dict,
    solve,
    violations,
)
from kfsem_csp.model.constraints import (
    JsonField,
    ObjectConstraint,
    PairConstraint,
    StoredDomain,
    StoredEdge,
    register,
    unregister,
)
from kfsem_csp.model.constraints import stored as stored_form
from kfsem_csp.model.constraints.stored import real
from kfsem_csp.model.describe import model_summary
from kfsem_csp.precision import at_least
from kfsem_csp.verify.candidate_matrix import reference_groupings


@dataclass(frozen=True, kw_only=True)
class FarApart(StoredEdge):
    """The target's object stands at least ``distance`` from the source's (in x-y)."""

    distance: float
    json_fields: ClassVar[tuple[JsonField, ...]] = (real("distance", low=0.0),)

    kind: ClassVar[str] = "far_apart"
    tag: ClassVar[str] = "far_apart"
    informative: ClassVar[int] = 4

    @property
    def id(self) -> str:
        return f"far:{self.source}-{self.target}"

    @classmethod
    def json_key(cls, source, target, entry) -> str:
        return f"far:{source}-{target}"

    def sentence(self) -> str:
        return f"{self.target} must stand at least {self.distance} m from {self.source}"

    def suggestion(self, demonstrations: int) -> str:
        return (f"{self.target} stood at least {self.distance} m from {self.source} in all "
                f"{demonstrations} demonstrations: if that does not matter, show one nearer")

    def pair_mask(self, columns, rows, cols, config) -> np.ndarray:
        xy = columns.scene.positions[:, :2]
        return at_least(np.linalg.norm(xy[rows][:, None] - xy[cols][None, :], axis=-1),
                        self.distance)

    def holds(self, scene, objects, config) -> bool:
        a, b = objects
        gap = float(np.linalg.norm(scene.positions[a, :2] - scene.positions[b, :2]))
        return bool(at_least(gap, self.distance))


@pytest.fixture
def far_apart():
    register(FarApart)
    yield FarApart
    unregister(FarApart)


def with_far_apart(distance: float) -> dict:
    """The stacking model's document with a FarApart edge from c2 to c3."""
    document = learn(scene_free_demonstrations()).to_dict()
    document["edges"].append({"source": "c2", "target": "c3", "key": "far:c2-c3",
                              "kind": "far_apart", "distance": distance, "evidence": {}})
    return document


def scene_free_demonstrations():
    from kfsem_csp import demonstrations_from_dict

    return demonstrations_from_dict(stacking_document())


def two_pairs():
    """Red cubes O1 (0, 0), O3 (0.2, 0); red cylinders O2 (0, 0.5), O4 (0.2, 0.5)."""
    objects = []
    for i in range(2):
        objects.append(toy(f"O{2 * i + 1}", 0.2 * i, 0.0, color="red", shape="cube", size=0.04))
        objects.append(toy(f"O{2 * i + 2}", 0.2 * i, 0.5, color="red", shape="cylinder",
                           size=0.03))
    return scene_from_dict(scene(objects))


def brute_force(model, room):
    ids = room.object_ids
    found = []
    for objects in itertools.product(ids, repeat=len(model.object_groups)):
        assignment = dict(zip(model.object_groups, objects))
        if not violations(model, room, assignment):
            found.append(assignment)
    return found


def test_a_registered_kind_loads_solves_and_enumerates(far_apart):
    model = model_from_dict(with_far_apart(0.52))
    assert isinstance(model.constraint("far:c2-c3"), FarApart)
    room = two_pairs()
    expected = [{"c2": "O1", "c3": "O4"}, {"c2": "O3", "c3": "O2"}]  # the diagonals only
    assert [s.assignment for s in enumerate_groupings(model, room)] == expected
    assert solve(model, room).assignment == expected[0]
    assert reference_groupings(model, room) == expected == brute_force(model, room)
    assert violations(model, room, {"c2": "O1", "c3": "O2"}) == ["far:c2-c3"]


def test_a_registered_kind_explains_a_failure(far_apart):
    model = model_from_dict(with_far_apart(1.0))
    why = explain(model, two_pairs())
    assert [c.id for c in why.core] == ["far:c2-c3"]
    (reason,) = why.why
    assert reason.constraint == "far:c2-c3"
    # Nothing stands 1 m apart, whatever the domains: the core is this constraint alone.
    assert why.reasons == ("c3 must stand at least 1.0 m from c2; c2 can be O1, O2, O3, O4, "
                           "and c3 can be O1, O2, O3, O4.",)
    assert {c.object_id for c in why.closest["c2"]} == {"O1", "O2", "O3"}


def test_a_registered_kind_saves_loads_summarises_and_draws(far_apart, tmp_path):
    model = model_from_dict(with_far_apart(0.52))
    save_model(model, tmp_path / "model.json")
    assert load_model(tmp_path / "model.json") == model
    assert "c3 must stand at least 0.52 m from c2" in model_summary(model)
    pytest.importorskip("matplotlib")
    from kfsem_csp.plot import draw

    draw(model, tmp_path / "model.png", scene=two_pairs())
    assert (tmp_path / "model.png").stat().st_size > 0


def test_a_registered_kind_gives_its_advice_in_the_learning_report(far_apart):
    model = model_from_dict(with_far_apart(0.52))
    n = len(model.demonstration_names)
    assert (f"c3 stood at least 0.52 m from c2 in all {n} demonstrations: if that does not "
            "matter, show one nearer") in learning_report(model).suggestions


def test_a_registered_kind_is_kept_in_every_repetition_of_a_plan(far_apart):
    model, room = model_from_dict(with_far_apart(0.52)), two_pairs()
    plan = plan_repetitions(model, room)
    # Two repetitions, each a diagonal: a cube and the cylinder on its side stand 0.5 m
    # apart, nearer than 0.52.
    assert [s.assignment for s in plan.repetitions] == [{"c2": "O1", "c3": "O4"},
                                                        {"c2": "O3", "c3": "O2"}]
    assert all(violations(model, room, s.assignment) == [] for s in plan.repetitions)


def test_its_own_field_checks_name_the_place(far_apart):
    document = with_far_apart(-1.0)
    with pytest.raises(ModelFileError, match="constraint 'far:c2-c3': 'distance' is -1.0"):
        model_from_dict(document)
    document = with_far_apart(0.5)
    document["edges"][-1]["key"] = "far:c3-c2"
    with pytest.raises(ModelFileError, match="its key must be 'far:c2-c3'"):
        model_from_dict(document)


def test_an_unregistered_kind_is_refused_by_name():
    with pytest.raises(ModelFileError, match="'kind' is 'far_apart', expected one of"):
        model_from_dict(with_far_apart(0.52))


def recipe_names() -> set[str]:
    """The plain names in backticks in the steps of docs/architecture.md's recipe."""
    text = (Path(__file__).resolve().parent.parent / "docs" / "architecture.md").read_text()
    steps = text.split("## How to add a constraint kind", 1)[1]
    lines = [line for line in steps.splitlines() if re.match(r"\d+\. ", line)]
    assert len(lines) == 10, "the recipe has ten steps"
    return {name for line in lines for name in re.findall(r"`@?([A-Za-z_]+)`", line)}


def known(name: str) -> bool:
    from kfsem_csp.io import document_checks
    from kfsem_csp.model import constraints

    families = (StoredEdge, StoredDomain, PairConstraint, ObjectConstraint)
    declared = {a for cls in families for c in cls.__mro__
                for a in getattr(c, "__annotations__", {})}
    return (name in declared or any(hasattr(owner, name) for owner in (
        *families, constraints, stored_form, document_checks, precision)))


def test_every_name_in_the_documented_recipe_exists():
    names = recipe_names()
    assert {"PairConstraint", "check_json", "pair_mask", "holds", "register"} <= names
    assert [name for name in sorted(names) if not known(name)] == []
