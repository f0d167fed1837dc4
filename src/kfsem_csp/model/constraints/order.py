"""An ordering of a continuous attribute between two groups: larger, or smaller.

JSON form (an edge from the earlier group)::

    {"kind": "order", "attribute": "size", "larger": true, "margin": 0.002,
     "evidence": {"source": [...], "target": [...]}}

With ``larger`` true the target's value must exceed the source's by at least ``margin``
(``target - source >= margin``, the bound inclusive with the shared slack); with
``larger`` false it must fall short of it by as much. Learned when every demonstration
orders the two groups' values the same way, unless the linear relations tying them already
order them so (see :func:`kfsem_csp.learn.attribute_constraints.order_constraints`).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...pair_sets import KeyIntervals, first_true, per_object, value_ranks
from ...precision import at_least
from .base import Shown, number_text, raw_value, real_number
from .registry import register
from .stored import JsonField, StoredEdge, declared_attribute, flag, real

if TYPE_CHECKING:
    from ...config import LearningConfig
    from ...records import Scene
    from ...reproduce.scene_typing import SceneColumns

__all__ = ["OrderRelation"]


def _key(source: str, target: str, attribute: str) -> str:
    return f"order:{source}-{target}:{attribute}"


@register
@dataclass(frozen=True, kw_only=True)
class OrderRelation(StoredEdge):
    """The target's value is larger (or smaller) than the source's by ``margin``."""

    attribute: str
    larger: bool
    margin: float

    kind: ClassVar[str] = "order"
    tag: ClassVar[str] = "order"
    informative: ClassVar[int] = 2
    json_fields: ClassVar[tuple[JsonField, ...]] = (
        declared_attribute("continuous"), flag("larger"), real("margin", low=0.0))

    @functools.cached_property
    def id(self) -> str:
        return _key(self.source, self.target, self.attribute)

    @classmethod
    def json_key(cls, source: str, target: str, entry: Mapping[str, Any]) -> str:
        return _key(source, target, entry["attribute"])

    def _word(self) -> str:
        return "larger" if self.larger else "smaller"

    def sentence(self) -> str:
        return (f"{self.target}'s {self.attribute} must be {self._word()} than "
                f"{self.source}'s (by at least {number_text(self.margin)})")

    def label(self) -> str:
        return f"{self._word()} {self.attribute}"

    def shown_attributes(self) -> tuple[str, ...]:
        return (self.attribute,)

    def chance(self, shown: Shown) -> float | None:
        """One order of the groups its orderings connect, in every demonstration."""
        return shown.order_chance(self)

    def suggestion(self, demonstrations: int) -> str | None:
        word, other = ("larger", "smaller") if self.larger else ("smaller", "larger")
        return (f"{self.target}'s {self.attribute} was {word} than {self.source}'s in every "
                f"demonstration: if that does not matter, show one where it is {other}")

    def ordered_values_of(self) -> str | None:
        return self.attribute

    def _lead(self, source: Any, target: Any) -> Any:
        """By how much the target leads the source in the demanded direction."""
        return target - source if self.larger else source - target

    def pair_set(self, columns: SceneColumns, rows: np.ndarray, cols: np.ndarray,
                 config: LearningConfig) -> KeyIntervals:
        distinct, ranks = value_ranks(columns.numbers[self.attribute])
        everyone = np.arange(distinct.size)  # per distinct value: sizes repeat

        def accepts(candidate: np.ndarray, who: np.ndarray) -> np.ndarray:
            return at_least(self._lead(distinct[who], candidate), self.margin)

        if self.larger:  # accepted: every value from the first accepted one up
            low = first_true(distinct, everyone, accepts)
            high = np.full(distinct.size, distinct.size - 1, dtype=np.int64)
        else:  # accepted: every value up to the last accepted one
            low = np.zeros(distinct.size, dtype=np.int64)
            high = first_true(distinct, everyone, lambda v, who: ~accepts(v, who)) - 1
        low, high = per_object(ranks, low, high)
        return KeyIntervals(ranks, low, high, f"rank:{self.attribute}", self.id)

    def pair_mask(self, columns: SceneColumns, rows: np.ndarray, cols: np.ndarray,
                  config: LearningConfig) -> np.ndarray:
        values = columns.numbers[self.attribute]

        def block(part: np.ndarray) -> np.ndarray:
            with np.errstate(invalid="ignore"):  # a missing value (NaN) passes nothing
                return at_least(self._lead(values[part][:, None], values[cols][None, :]),
                                self.margin)

        return columns.in_blocks(rows, cols, block)

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        source, target = (real_number(raw_value(scene, self.attribute, o)) for o in objects)
        if source is None or target is None:
            return False
        return bool(at_least(self._lead(source, target), self.margin))
