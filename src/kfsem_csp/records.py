"""Records of loaded input: demonstrations and scenes as read-only arrays.

Arrays, not per-object records, because every later stage is vectorised over
objects and keyframes. Quaternions are (x, y, z, w), the order scipy and ROS
use. Discrete attribute values are kept as given (strings or integers) in
object arrays, with ``None`` where an object does not have the attribute;
continuous values are floats with NaN where missing.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np

__all__ = [
    "AttributeKind",
    "Demonstration",
    "DemonstrationSet",
    "Scene",
    "natural_key",
]

AttributeKind = Literal["discrete", "continuous"]


def natural_key(text: str) -> tuple:
    """Sort key that orders 'O2' before 'O10'."""
    return tuple(int(part) if part.isdigit() else part for part in re.split(r"(\d+)", text))


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstration: m keyframes over the same n objects.

    ``object_ids[k]`` names the object on axis 1 of every per-object array.
    ``held`` is ``None`` when no object of the demonstration said ``held``
    (the grasp state is then derived from the gripper).
    """

    name: str
    object_ids: tuple[str, ...]
    ee_positions: np.ndarray  # (m, 3)
    ee_orientations: np.ndarray  # (m, 4)
    gripper_closed: np.ndarray  # (m,) bool
    positions: np.ndarray  # (m, n, 3)
    orientations: np.ndarray  # (m, n, 4)
    extents: np.ndarray  # (m, n, 3)
    held: np.ndarray | None  # (m, n) bool
    discrete: Mapping[str, np.ndarray]  # name -> (m, n) object
    continuous: Mapping[str, np.ndarray]  # name -> (m, n) float

    def __post_init__(self) -> None:
        for name in ("ee_positions", "ee_orientations", "gripper_closed", "positions",
                     "orientations", "extents", "held"):
            value = getattr(self, name)
            if value is not None:
                _frozen(value)
        for table in (self.discrete, self.continuous):
            for value in table.values():
                _frozen(value)

    @property
    def n_keyframes(self) -> int:
        return int(self.ee_positions.shape[0])

    @property
    def n_objects(self) -> int:
        return len(self.object_ids)

    def attribute(self, name: str, keyframe: int, obj: int) -> object:
        """The value of one attribute (``None`` when missing)."""
        if name in self.discrete:
            return self.discrete[name][keyframe, obj]
        value = float(self.continuous[name][keyframe, obj])
        return None if np.isnan(value) else value


@dataclass(frozen=True, eq=False)
class DemonstrationSet:
    """A demonstrations file: the attribute schema and every demonstration."""

    demonstrations: tuple[Demonstration, ...]
    attributes: Mapping[str, AttributeKind]
    frame: str = "world"
    source: str | None = None

    @property
    def discrete_attributes(self) -> tuple[str, ...]:
        return tuple(n for n, kind in self.attributes.items() if kind == "discrete")

    @property
    def continuous_attributes(self) -> tuple[str, ...]:
        return tuple(n for n, kind in self.attributes.items() if kind == "continuous")


@dataclass(frozen=True, eq=False)
class Scene:
    """A scene to reproduce a task in.

    Objects are stored sorted by id (naturally: O2 before O10), so the order
    of the file's list never changes a result. Attribute values are kept raw
    (``None`` where missing): the task model's schema decides their kind.
    """

    object_ids: tuple[str, ...]
    positions: np.ndarray  # (n, 3)
    orientations: np.ndarray  # (n, 4)
    extents: np.ndarray  # (n, 3)
    attributes: Mapping[str, tuple]  # name -> n raw values
    frame: str = "world"
    source: str | None = None

    def __post_init__(self) -> None:
        for array in (self.positions, self.orientations, self.extents):
            _frozen(array)

    @property
    def n_objects(self) -> int:
        return len(self.object_ids)

    def index_of(self, object_id: str) -> int:
        return self.object_ids.index(object_id)
