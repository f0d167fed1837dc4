"""A spatial relation between a keyframe group's object and a situational group's.

JSON form (an edge from the anchor to the situational group)::

    {"kind": "relation", "relation": "on", "evidence": {"objects": [[...], ...]}}

``on``: the source's object is on or in the target's; ``has``: the target's is on or in
the source's; ``next_to``: they stand side by side (:mod:`kfsem_csp.geometry`).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...geometry import RELATIONS, relation_matrix, relation_pairs_in
from ...io.document_checks import Place, choice_field, show
from ...pair_sets import SparsePairs
from .registry import register
from .stored import JsonField, StoredEdge

if TYPE_CHECKING:
    from ...config import LearningConfig
    from ...io.document_checks import ModelIndex
    from ...records import Scene
    from ...reproduce.scene_typing import SceneColumns

__all__ = ["SpatialRelation"]

_SENTENCES = {"on": "{a} must be on or in {b}", "next_to": "{a} must be next to {b}",
              "has": "{b} must be on or in {a}"}
_LABELS = {"on": "on", "next_to": "next to", "has": "has"}
_PARTNERS = {"on": "{} is on or in {}", "next_to": "next to {}: {}", "has": "on or in {}: {}"}


def _check_relation(entry: Mapping[str, Any], place: Place, index: ModelIndex) -> None:
    """A relation, the one of its target, a situational group anchored at its source."""
    relation = choice_field(entry, "relation", place, RELATIONS)
    u, v = entry["source"], entry["target"]
    target = index.nodes[v]
    if target["kind"] != "situational":
        raise place.fail(f"its target {show(v)} is not a situational group")
    if target["anchor"] != u or target["relation"] != relation:
        raise place.fail(f"group {show(v)} has anchor {show(target['anchor'])} and "
                         f"relation {target['relation']!r}, but this constraint runs from "
                         f"{show(u)} with relation {relation!r}")


@register
@dataclass(frozen=True, kw_only=True)
class SpatialRelation(StoredEdge):
    """The source's object stands in ``relation`` to the target's."""

    relation: str

    kind: ClassVar[str] = "relation"
    tag: ClassVar[str] = "relation"
    informative: ClassVar[int] = 4
    json_fields: ClassVar[tuple[JsonField, ...]] = (
        JsonField("relation", _check_relation, keyed=True),)

    @staticmethod
    def key(source: str, relation: str, target: str) -> str:
        """The id of the relation ``source -relation-> target``."""
        return f"relation:{source}-{relation}-{target}"

    @functools.cached_property
    def id(self) -> str:
        return self.key(self.source, self.relation, self.target)

    @classmethod
    def json_key(cls, source: str, target: str, entry: Mapping[str, Any]) -> str:
        return cls.key(source, entry["relation"], target)

    def sentence(self) -> str:
        return _SENTENCES[self.relation].format(a=self.source, b=self.target)

    def label(self) -> str:
        return _LABELS[self.relation]

    def partner_form(self) -> str | None:
        return _PARTNERS[self.relation]

    def suggestion(self, demonstrations: int) -> str | None:
        return (f"{self.target} ({self.sentence()}) was there in every demonstration: if it "
                "does not matter, show one without it")

    def placement(self, added_is_source: bool) -> str | None:
        # An added object can be put on or beside one that is there, never slid under it.
        if self.relation == "next_to":
            return "next_to"
        return "on" if added_is_source == (self.relation == "on") else None

    def pair_set(self, columns: SceneColumns, rows: np.ndarray, cols: np.ndarray,
                 config: LearningConfig) -> SparsePairs:
        i, j = relation_pairs_in(self.relation, columns.boxes, rows, cols, config)
        return SparsePairs.of(rows[i], cols[j])

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        source, target = objects
        if source == target:
            return False  # no object is on or next to itself
        # a pair's relation depends on its two boxes only: build those, not the scene's
        both = np.array([source, target])
        return bool(relation_matrix(self.relation, scene.positions[both], scene.orientations[both],
                                    scene.extents[both], np.array([0]), np.array([1]),
                                    config)[0, 0])
