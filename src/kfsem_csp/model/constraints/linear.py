"""A linear relation of a continuous attribute between two groups (Eq. 14).

JSON form (an edge from the earlier, independent group)::

    {"kind": "linear", "attribute": "size", "slope": 1.0, "intercept": 0.08,
     "tolerance": 0.005, "correlation": 0.99,
     "evidence": {"independent": [...], "dependent": [...]}}

The target's value ``a`` and the source's ``b`` satisfy ``|a - (slope b + intercept)|
<= tolerance``, the bound inclusive with the shared slack.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...pair_sets import KeyIntervals, first_true, per_object, value_ranks
from ...precision import at_most
from .base import Shown, number_text, raw_value, real_number
from .registry import register
from .stored import JsonField, StoredEdge, declared_attribute, real

if TYPE_CHECKING:
    from ...config import LearningConfig
    from ...records import Scene
    from ...reproduce.scene_typing import SceneColumns

__all__ = ["LinearRelation"]


def _key(source: str, target: str, attribute: str) -> str:
    return f"linear:{source}-{target}:{attribute}"


@register
@dataclass(frozen=True, kw_only=True)
class LinearRelation(StoredEdge):
    """``target = slope * source + intercept`` within ``tolerance``, on one attribute."""

    attribute: str
    slope: float
    intercept: float
    tolerance: float
    correlation: float

    kind: ClassVar[str] = "linear"
    tag: ClassVar[str] = "linear"
    informative: ClassVar[int] = 2
    json_fields: ClassVar[tuple[JsonField, ...]] = (
        declared_attribute("continuous"), real("slope"), real("intercept"),
        real("tolerance", low=0.0), real("correlation", low=-1.0, high=1.0))

    @functools.cached_property
    def id(self) -> str:
        return _key(self.source, self.target, self.attribute)

    @classmethod
    def json_key(cls, source: str, target: str, entry: Mapping[str, Any]) -> str:
        return _key(source, target, entry["attribute"])

    def _formula(self) -> str:
        offset = number_text(abs(self.intercept))
        # An intercept that reads as 0 is "+ 0" whatever the sign of its last bits, which
        # another CPU's linear algebra may flip.
        sign = "+" if self.intercept >= 0 or offset == "0" else "-"
        return f"{number_text(self.slope)} x {{}} {sign} {offset}"

    def sentence(self) -> str:
        return (f"{self.target}'s {self.attribute} must be "
                f"{self._formula().format(self.source + chr(39) + 's')} "
                f"(within {number_text(self.tolerance)})")

    def label(self) -> str:
        return f"{self.attribute} = {self._formula().format(self.attribute)}"

    def shown_attributes(self) -> tuple[str, ...]:
        return (self.attribute,)

    def chance(self, shown: Shown) -> float | None:
        """The correlation's p-value over the distinct points shown."""
        return shown.line_chance(self, self.evidence["independent"], self.evidence["dependent"])

    def suggestion(self, demonstrations: int) -> str | None:
        return (f"{self.target}'s {self.attribute} followed {self.source}'s in every "
                f"demonstration ({self.sentence()}): if that does not matter, show one where "
                "it does not")

    def ordered_values_of(self) -> str | None:
        return self.attribute

    def pair_set(self, columns: SceneColumns, rows: np.ndarray, cols: np.ndarray,
                 config: LearningConfig) -> KeyIntervals:
        distinct, ranks = value_ranks(columns.numbers[self.attribute])
        with np.errstate(over="ignore"):
            centre = self.slope * distinct + self.intercept  # per distinct value: sizes repeat

            def accepts(candidate: np.ndarray, who: np.ndarray) -> np.ndarray:
                return at_most(np.abs(candidate - centre[who]), self.tolerance)

            # Accepted values are those between the first accepted one at or below the
            # centre and the last at or above it: the float test is monotone on each side.
            everyone = np.arange(distinct.size)
            low = first_true(distinct, everyone,
                             lambda v, who: accepts(v, who) | (v >= centre[who]))
            past = first_true(distinct, everyone,
                              lambda v, who: ~accepts(v, who) & (v > centre[who]))
        low, high = per_object(ranks, low, past - 1)
        return KeyIntervals(ranks, low, high, f"rank:{self.attribute}", f"{self.id}")

    def pair_mask(self, columns: SceneColumns, rows: np.ndarray, cols: np.ndarray,
                  config: LearningConfig) -> np.ndarray:
        values = columns.numbers[self.attribute]

        def block(part: np.ndarray) -> np.ndarray:
            b, a = values[part][:, None], values[cols][None, :]
            with np.errstate(invalid="ignore", over="ignore"):  # a missing value passes nothing
                residual = np.abs(a - (self.slope * b + self.intercept))
            return at_most(residual, self.tolerance)

        return columns.in_blocks(rows, cols, block)

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        b, a = (real_number(raw_value(scene, self.attribute, o)) for o in objects)
        if a is None or b is None:
            return False
        return bool(at_most(abs(a - (self.slope * b + self.intercept)), self.tolerance))
