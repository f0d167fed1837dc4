"""Identity: two groups select one object, or two different objects.

JSON form (an edge from the earlier group)::

    {"kind": "same_object", "evidence": {"objects": [["O1", "O1"], ...]}}
    {"kind": "distinct_object", "evidence": {"objects": [["O1", "O2"], ...]}}

The paper has neither; the candidate matrix can leave them out.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from ...io.document_checks import Place, show
from .base import PairEncoder, PairMasks
from .registry import register
from .stored import StoredEdge

if TYPE_CHECKING:
    from ...config import LearningConfig
    from ...io.document_checks import ModelIndex
    from ...records import Scene
    from ...reproduce.scene_typing import SceneColumns

__all__ = ["SameObject", "DistinctObject"]


@dataclass(frozen=True, kw_only=True)
class _Identity(StoredEdge):
    prefix: ClassVar[str]
    opposite: ClassVar[str]  # the tag of the kind a pair cannot also have
    relaxable: ClassVar[bool] = False  # they record how many objects the task used

    @functools.cached_property
    def id(self) -> str:
        return f"{self.prefix}:{self.source}-{self.target}"

    @classmethod
    def json_key(cls, source: str, target: str, entry: Mapping[str, Any]) -> str:
        return f"{cls.prefix}:{source}-{target}"

    @classmethod
    def check_more(cls, entry: Mapping[str, Any], place: Place, index: ModelIndex) -> None:
        u, v = entry["source"], entry["target"]
        if any(e["kind"] == cls.opposite and (e["source"], e["target"]) == (u, v)
               for e in index.edges):
            raise place.fail(f"groups {show(u)} and {show(v)} cannot also be {cls.opposite}")


@register
@dataclass(frozen=True, kw_only=True)
class SameObject(_Identity):
    """Both groups select the same object (it was one object in every demonstration)."""

    kind: ClassVar[str] = "same_object"
    tag: ClassVar[str] = "same_object"
    prefix: ClassVar[str] = "same"
    identity: ClassVar[Literal["same", "distinct"] | None] = "same"
    opposite: ClassVar[str] = "distinct_object"
    informative: ClassVar[int] = 1

    def sentence(self) -> str:
        return f"{self.source} and {self.target} must be the same object"

    def label(self) -> str:
        return "same object"

    def pair_mask(self, columns: SceneColumns, rows: np.ndarray, cols: np.ndarray,
                  config: LearningConfig) -> np.ndarray:
        return rows[:, None] == cols[None, :]

    def narrow(self, rows: np.ndarray, cols: np.ndarray,
               masks: PairMasks) -> tuple[np.ndarray, np.ndarray]:
        both = np.intersect1d(rows, cols)
        return both, both

    def rejects(self, obj: int, as_source: bool, partners: np.ndarray, masks: PairMasks) -> bool:
        return not bool(np.isin(obj, partners))

    def encode(self, encoder: PairEncoder, literal: Any) -> None:
        encoder.same_object(self, literal)

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        return objects[0] == objects[1]


@register
@dataclass(frozen=True, kw_only=True)
class DistinctObject(_Identity):
    """The groups select different objects (they differed in every demonstration)."""

    kind: ClassVar[str] = "distinct_object"
    tag: ClassVar[str] = "distinct_object"
    prefix: ClassVar[str] = "distinct"
    identity: ClassVar[Literal["same", "distinct"] | None] = "distinct"
    opposite: ClassVar[str] = "same_object"
    informative: ClassVar[int] = 0

    def sentence(self) -> str:
        return f"{self.source} and {self.target} must be different objects"

    def label(self) -> str:
        return "different objects"

    @classmethod
    def count_line(cls, count: int) -> str:
        return f"{count} pair{'' if count == 1 else 's'} of groups must be different objects"

    def pair_mask(self, columns: SceneColumns, rows: np.ndarray, cols: np.ndarray,
                  config: LearningConfig) -> np.ndarray:
        return rows[:, None] != cols[None, :]

    def narrow(self, rows: np.ndarray, cols: np.ndarray,
               masks: PairMasks) -> tuple[np.ndarray, np.ndarray]:
        return rows, cols  # all-different propagation is CP-SAT's job

    def rejects(self, obj: int, as_source: bool, partners: np.ndarray, masks: PairMasks) -> bool:
        # Only when obj is the other group's one candidate; with none at all, the other
        # group's domain is the reason, not this constraint.
        return bool(partners.size == 1 and partners[0] == obj)

    def encode(self, encoder: PairEncoder, literal: Any) -> None:
        encoder.different_objects(self, literal)

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        return objects[0] != objects[1]
