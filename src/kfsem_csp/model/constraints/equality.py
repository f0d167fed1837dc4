"""Equal discrete values between groups (Eq. 12-13), one edge per link of a chain.

JSON form (an edge from the earlier group)::

    {"kind": "equal", "attribute": "color", "chain": ["c2", "c4", "c6"],
     "evidence": {"values": [...]}}

A chain c2-c4-c6 is stored as the edges c2-c4 and c4-c6, each listing the whole chain.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from itertools import pairwise
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...io.document_checks import Place, list_field, show, wrong
from ...pair_sets import KeyIntervals
from .base import Shown, raw_value, same_value
from .registry import register
from .stored import JsonField, StoredEdge, declared_attribute

if TYPE_CHECKING:
    from ...config import LearningConfig
    from ...io.document_checks import ModelIndex
    from ...records import Scene
    from ...reproduce.scene_typing import SceneColumns

__all__ = ["EqualityChain"]


def _key(source: str, target: str, attribute: str) -> str:
    return f"equal:{source}-{target}:{attribute}"


def _check_chain(entry: Mapping[str, Any], place: Place, index: ModelIndex) -> None:
    """The chain names object-selecting groups in order, holding this edge's two side by
    side, and every edge of the model on its groups and attribute lists the same chain."""
    u, v, shared = entry["source"], entry["target"], entry["attribute"]
    chain = list_field(entry, "chain", place)
    for i, name in enumerate(chain):
        if not isinstance(name, str) or name not in index.nodes or not index.selects_object(name):
            raise wrong(place, f"chain[{i}]", name, "an object-selecting group's id")
    if any(index.order(a) >= index.order(b) for a, b in pairwise(chain)):
        raise wrong(place, "chain", chain, "groups in order, each once")
    if not any((a, b) == (u, v) for a, b in pairwise(chain)):
        raise wrong(place, "chain", chain, f"a chain holding {u!r} and {v!r} side by side")
    for a, b in pairwise(chain):
        key = _key(a, b, shared)
        if not any(e["key"] == key and e.get("chain") == chain for e in index.edges):
            raise place.fail(f"its chain needs the constraint {key!r} with the same chain")
    members = set(chain)
    for other in index.edges:
        if (other["kind"] == EqualityChain.tag and other.get("attribute") == shared
                and members & {other["source"], other["target"]}
                and other.get("chain") != chain):
            raise place.fail(f"constraint {show(other['key'])} shares a group with its "
                             "chain but lists another chain; a chain must list all of its "
                             "groups")


@register
@dataclass(frozen=True, kw_only=True)
class EqualityChain(StoredEdge):
    """Source and target objects have the same value of a discrete attribute."""

    attribute: str
    chain: tuple[str, ...]

    kind: ClassVar[str] = "equal"
    tag: ClassVar[str] = "equal"
    informative: ClassVar[int] = 3
    json_fields: ClassVar[tuple[JsonField, ...]] = (
        declared_attribute("discrete"), JsonField("chain", _check_chain, read=tuple))

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "chain", tuple(self.chain))

    @functools.cached_property
    def id(self) -> str:
        return _key(self.source, self.target, self.attribute)

    @classmethod
    def json_key(cls, source: str, target: str, entry: Mapping[str, Any]) -> str:
        return _key(source, target, entry["attribute"])

    def sentence(self) -> str:
        return f"{self.source} and {self.target} must have the same {self.attribute}"

    def label(self) -> str:
        return f"same {self.attribute}"

    def shown_attributes(self) -> tuple[str, ...]:
        return (self.attribute,)

    def chance(self, shown: Shown) -> float | None:
        """Random objects holding the first group's value, for each other group of the
        chain, in every demonstration; asked at the chain's first link only (a chain is
        one question)."""
        if self.source != self.chain[0]:
            return None
        first = shown.observed(self.chain[0], self.attribute)
        shares = shown.shares_holding(self.attribute, first)
        return math.prod(share ** (len(self.chain) - 1) for share in shares)

    def suggestion(self, demonstrations: int) -> str | None:
        return (f"{self.source} and {self.target} had the same {self.attribute} in every "
                "demonstration: if that does not matter, show one where they differ")

    def equal_values_of(self) -> str | None:
        return self.attribute

    def pair_set(self, columns: SceneColumns, rows: np.ndarray, cols: np.ndarray,
                 config: LearningConfig) -> KeyIntervals:
        code = columns.codes[self.attribute]
        bound = np.where(code >= 0, code, -2)  # no value: -2, which no object's key is
        name = f"code:{self.attribute}"
        return KeyIntervals(code, bound, bound, name, name)

    def pair_mask(self, columns: SceneColumns, rows: np.ndarray, cols: np.ndarray,
                  config: LearningConfig) -> np.ndarray:
        code = columns.codes[self.attribute]

        def block(part: np.ndarray) -> np.ndarray:
            a, b = code[part][:, None], code[cols][None, :]
            return (a == b) & (a >= 0)

        return columns.in_blocks(rows, cols, block)

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        source, target = objects
        return same_value(raw_value(scene, self.attribute, source),
                          raw_value(scene, self.attribute, target))
