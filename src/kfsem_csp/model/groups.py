"""A keyframe group as a task model hands it out: a frozen record, not the graph's node.

``role`` is ``"initial"`` (c1, the scene before the demonstration), ``"keyframe"`` (a
robot keyframe: ``action``, ``gripper``, ``frame`` and the averaged relative ``pose``) or
``"situational"`` (an object standing in ``relation`` to its ``anchor`` group's object).
The fields are those of the model file (``docs/model-schema.md``, where ``role`` is the
node's ``kind``); ``domains`` are the group's unary constraints.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .constraints import ObjectConstraint
from .constraints.base import frozen

__all__ = ["Group", "Pose"]


@dataclass(frozen=True)
class Pose:
    """A keyframe's end-effector pose relative to its frame, averaged over demonstrations."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]  # x, y, z, w
    position_std: tuple[float, float, float]
    angular_std_deg: float

    @classmethod
    def from_json(cls, entry: Mapping[str, Any]) -> Pose:
        x, y, z = entry["position"]
        qx, qy, qz, qw = entry["orientation"]
        sx, sy, sz = entry["position_std"]
        return cls((x, y, z), (qx, qy, qz, qw), (sx, sy, sz), entry["angular_std_deg"])


@dataclass(frozen=True)
class Group:
    """One keyframe group of a task model, read-only."""

    name: str
    role: str  # "initial", "keyframe" or "situational" (the file's node "kind")
    order: int
    action: str | None = None  # "grasp", "release" or "change" (keyframe groups)
    gripper: str | None = None  # "open" or "closed" (keyframe groups)
    frame: str | None = None  # "object" or "base" (keyframe groups)
    pose: Pose | None = None  # keyframe groups
    effect: Mapping[str, Any] = field(default_factory=dict)
    anchor: str | None = None  # situational groups
    relation: str | None = None  # situational groups
    domains: tuple[ObjectConstraint, ...] = ()
    evidence: Mapping[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "effect", frozen(self.effect))
        object.__setattr__(self, "evidence", frozen(self.evidence))

    @property
    def selects_object(self) -> bool:
        """Whether the group picks a scene object (one CP-SAT variable)."""
        return self.role == "situational" or (self.role == "keyframe" and self.frame == "object")

    @property
    def kind(self) -> str:
        """Deprecated name of :attr:`role` ("kind" names constraint families only)."""
        warnings.warn("Group.kind is now Group.role", DeprecationWarning, stacklevel=2)
        return self.role

    def domain(self, attribute: str) -> ObjectConstraint:
        """The group's unary constraint on an attribute (``KeyError`` when it has none)."""
        for constraint in self.domains:
            if constraint.attribute == attribute:
                return constraint
        raise KeyError(f"group {self.name} has no unary constraint on {attribute!r}")

    @classmethod
    def from_node(cls, name: str, node: Mapping[str, Any],
                  domains: tuple[ObjectConstraint, ...]) -> Group:
        return cls(name=name, role=node["kind"], order=node["order"], action=node.get("action"),
                   gripper=node.get("gripper"), frame=node.get("frame"),
                   pose=Pose.from_json(node["pose"]) if "pose" in node else None,
                   effect=node.get("effect", {}), anchor=node.get("anchor"),
                   relation=node.get("relation"), domains=domains,
                   evidence=node.get("evidence", {}))
