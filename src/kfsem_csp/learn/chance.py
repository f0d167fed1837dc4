"""How likely chance alone would have shown each learned constraint: the doubtful ones.

Few demonstrations cannot tell an intended value from an accidental one: a red area chosen
three times among five colours, about (1/5)^3, and a toy that happened to be yellow three
times among six, about (1/6)^3, look the same to any threshold. So learning keeps both and
records, for every learned constraint that chance would show with probability at least
``question_chance``, that chance: the model's ``doubtful`` list, which the asking stage
(:mod:`kfsem_csp.asking`) turns into questions for the teacher. Recording it changes no
constraint and no reproduction.

Each kind says what its chance is (:meth:`~kfsem_csp.Constraint.chance`), asking
:class:`Shown` what the demonstrations' first keyframes (the scenes the teacher chose from)
held:

* a discrete value: per demonstration, the share of objects holding it, multiplied;
* a continuous range: per demonstration, the share of objects whose value lies in it;
* an equality chain of k groups: per demonstration, the share of objects holding the first
  group's value, to the power k - 1, multiplied;
* a line: Pearson's p-value over its *distinct* points (points within
  ``continuous_change_tolerance`` in both values count once), 1 when fewer than three are
  distinct: a teacher who reuses sizes shows a line through two points, which any two
  points make;
* an ordering: (k!)^(1 - n) for the k groups the orderings on its attribute connect;
* identities, "on" and "has": none (an object on another was put there).

A situational "next to" group is doubtful with the chance that objects drawn at random
would show the value they share
(:attr:`~kfsem_csp.learn.situational.SituationalGroup.chance`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import networkx as nx
import numpy as np

from ..config import LearningConfig
from ..model.constraints import Constraint
from ..model.constraints.base import real_number, same_value
from ..records import DemonstrationSet
from .attribute_constraints import correlation_p_value, order_chance
from .situational import SituationalGroup

__all__ = ["Shown", "doubtful_constraints", "distinct_points"]


def distinct_points(independent: Sequence[float], dependent: Sequence[float],
                    tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """The points (b, a) with those within ``tolerance`` of an earlier one in both values
    left out: a teacher who shows the same two sizes twice has shown one point."""
    kept: list[tuple[float, float]] = []
    for b, a in zip(independent, dependent):
        if not any(abs(b - kb) <= tolerance and abs(a - ka) <= tolerance for kb, ka in kept):
            kept.append((b, a))
    array = np.asarray(kept, dtype=float).reshape(-1, 2)
    return array[:, 0], array[:, 1]


class Shown:
    """What the demonstrations showed: every object's values in each first keyframe, each
    group's values, and the orderings learned (:class:`~kfsem_csp.model.constraints.base.Shown`)."""

    def __init__(self, demos: DemonstrationSet, observations: Mapping[str, Mapping[str, tuple]],
                 constraints: Sequence[Constraint], config: LearningConfig) -> None:
        self._values = {name: [[demo.attribute(name, 0, k) for k in range(demo.n_objects)]
                               for demo in demos.demonstrations] for name in demos.attributes}
        self._observations, self._config = observations, config
        self._n = len(demos.demonstrations)
        self._constraints = constraints

    def shares_holding(self, attribute: str, values: Sequence[Any]) -> list[float]:
        return [sum(1 for v in objects if same_value(v, value)) / max(1, len(objects))
                for objects, value in zip(self._values[attribute], values)]

    def shares_within(self, attribute: str, low: float, high: float) -> list[float]:
        shares = []
        for objects in self._values[attribute]:
            numbers = [x for v in objects if (x := real_number(v)) is not None]
            shares.append(sum(1 for x in numbers if low <= x <= high) / max(1, len(numbers)))
        return shares

    def observed(self, group: str, attribute: str) -> tuple[Any, ...]:
        return tuple(self._observations[group][attribute])

    def line_chance(self, constraint: Constraint, independent: Sequence[float],
                    dependent: Sequence[float]) -> float:
        attribute = constraint.ordered_values_of() or ""
        tolerance = self._config.for_attribute(attribute).continuous_change_tolerance
        b, a = distinct_points(independent, dependent, tolerance)
        if b.size < 3 or not (np.ptp(b) > 0 and np.ptp(a) > 0):
            return 1.0
        return correlation_p_value(float(np.corrcoef(b, a)[0, 1]), int(b.size))

    def order_chance(self, constraint: Constraint) -> float:
        """Over the groups that constraints of its kind on its attribute connect."""
        attribute = constraint.ordered_values_of()
        connected = nx.Graph([c.groups for c in self._constraints if type(c) is type(constraint)
                              and c.ordered_values_of() == attribute])
        chain = len(nx.node_connected_component(connected, constraint.groups[0]))
        return order_chance(chain, self._n)


def doubtful_constraints(demos: DemonstrationSet, observations: Mapping[str, Mapping[str, tuple]],
                         constraints: Sequence[Constraint],
                         situational: Sequence[SituationalGroup],
                         config: LearningConfig) -> list[tuple[str, float]]:
    """(what, chance) for every learned constraint or situational group that chance would
    show with probability at least ``config.question_chance``, in model order (domains and
    edges as ``constraints`` lists them, then the situational groups); ``what`` is a
    constraint id, or a situational group's name."""
    shown = Shown(demos, observations, constraints, config)
    found = [(c.id, chance) for c in constraints
             if (chance := c.chance(shown)) is not None and chance >= config.question_chance]
    return [*found, *((s.name, s.chance) for s in situational
                      if s.chance is not None and s.chance >= config.question_chance)]
