"""Unary domains: a fixed discrete value, or a range of a continuous attribute (Eq. 11).

JSON form, under the group's ``unary`` keyed by attribute::

    "shape": {"kind": "discrete", "values": ["cube", "cube"], "value": "cube"}
    "size": {"kind": "continuous", "values": [...], "low": 0.035, "high": 0.045,
             "mean": 0.04, "std": 0.002}

``values`` are the demonstrations' values, ``mean`` and ``std`` their statistics.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...io.document_checks import Place, number_field, show
from ...precision import within
from .base import Shown, number_text, raw_value, real_number, same_value
from .registry import register
from .stored import JsonField, StoredDomain, discrete, discretes, real, reals

if TYPE_CHECKING:
    from ...config import LearningConfig
    from ...records import Scene
    from ...reproduce.scene_typing import SceneColumns

__all__ = ["ValueDomain", "RangeDomain"]


def _high(entry: Mapping[str, Any], place: Place) -> None:
    low, high = number_field(entry, "low", place), number_field(entry, "high", place)
    if low > high:
        raise place.fail(f"'low' is {show(low)} but 'high' is {show(high)}; a range needs "
                         "low <= high")


@register
@dataclass(frozen=True, kw_only=True)
class ValueDomain(StoredDomain):
    """The group's object has this discrete value (a string or a whole number)."""

    value: str | int
    values: tuple[Any, ...] = ()

    tag: ClassVar[str] = "discrete"
    attribute_kind: ClassVar[str] = "discrete"
    json_fields: ClassVar[tuple[JsonField, ...]] = (discrete("value"),
                                                    discretes("values", first=True))

    def condition(self) -> str:
        return f"{self.attribute} {self.value!r}"

    def domain_text(self) -> str:
        return f"{self.attribute} = {self.value}"

    def suggestion(self, demonstrations: int) -> str | None:
        return (f"all {demonstrations} demonstrations' {self.group} had {self.attribute} "
                f"{self.value!r}: if {self.attribute} does not matter for {self.group}, show "
                f"one of another {self.attribute}")

    def chance(self, shown: Shown) -> float | None:
        """Random objects holding the value in every demonstration."""
        shares = shown.shares_holding(self.attribute, [self.value] * len(self.values))
        return math.prod(shares)

    def object_mask(self, columns: SceneColumns) -> np.ndarray:
        return columns.codes[self.attribute] == columns.code_of(self.attribute, self.value)

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        return same_value(raw_value(scene, self.attribute, objects[0]), self.value)


@register
@dataclass(frozen=True, kw_only=True)
class RangeDomain(StoredDomain):
    """The group's object has a continuous value in ``[low, high]`` (inclusive bounds)."""

    low: float
    high: float
    mean: float
    std: float
    values: tuple[float, ...] = ()

    tag: ClassVar[str] = "continuous"
    attribute_kind: ClassVar[str] = "continuous"
    json_fields: ClassVar[tuple[JsonField, ...]] = (
        real("low"), JsonField("high", lambda entry, place, index: _high(entry, place)),
        real("mean"), real("std", low=0.0), reals("values", first=True))

    def condition(self) -> str:
        return f"{self.attribute} between {number_text(self.low)} and {number_text(self.high)}"

    def domain_text(self) -> str:
        return f"{self.attribute} in [{number_text(self.low)}, {number_text(self.high)}]"

    def suggestion(self, demonstrations: int) -> str | None:
        if self.std != 0:
            return None  # the demonstrations varied it already
        return (f"{self.group}'s {self.attribute} was {number_text(self.mean)} in every "
                f"demonstration: if it does not matter, show one of another {self.attribute}")

    def value_range(self) -> tuple[float, float] | None:
        return self.low, self.high

    def chance(self, shown: Shown) -> float | None:
        """Random objects' values in the range in every demonstration."""
        return math.prod(shown.shares_within(self.attribute, self.low, self.high))

    def object_mask(self, columns: SceneColumns) -> np.ndarray:
        return within(columns.numbers[self.attribute], self.low, self.high)

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        value = real_number(raw_value(scene, self.attribute, objects[0]))
        return value is not None and bool(within(value, self.low, self.high))
