"""What learning saw: support per constraint, warnings, and demonstrations worth adding.

``learning_report(model, demonstrations)`` reads the model's evidence (which values each
demonstration showed) and, given the demonstrations, what learning set aside (fumbled
grasps). Its suggestions say which extra demonstration would tell whether a learned
constraint matters: "all 3 demonstrations' c2 had color 'blue': if color does not matter
for c2, show one of another color". ``kfsem learn`` prints it.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterator
from itertools import combinations

import networkx as nx
import numpy as np

from ..config import LearningConfig
from ..model.task_model import TaskModel
from ..records import DemonstrationSet
from ..results import LearningReport
from .attribute_constraints import consistent_order, order_chance, ordered_by_ranges, varies
from .reduction import fumbles, reduce_demonstration

__all__ = ["LearningReport", "learning_report"]


def _orderings_left_to_chance(model: TaskModel) -> Iterator[str]:
    """Pairs of groups that every demonstration ordered alike on a continuous attribute, but
    too few demonstrations for that to be told from chance (``order_p_value``): no ordering
    was learned, and the operator may want one."""
    config = model.config
    groups = model.object_groups
    shown = model.one_per_object(groups)  # one group per object
    for name in (a for a, kind in model.attributes.items() if kind == "continuous"):
        settings = config.for_attribute(name)
        if not (math.isfinite(settings.order_margin) and 0 < settings.order_p_value < 1):
            continue  # no orderings, every consistent one kept, or none ever
        tied = nx.Graph()  # groups an ordering or a line on this attribute relates already
        tied.add_edges_from(c.groups for c in model.constraints()
                            if c.ordered_values_of() == name)
        for a, b in combinations(shown, 2):
            values_a, values_b = _varying_values(model, a, name), _varying_values(model, b, name)
            if values_a is None or values_b is None or (
                    a in tied and b in tied and nx.has_path(tied, a, b)):
                continue
            n = len(values_a)
            order = consistent_order(a, b, values_a, values_b, settings.order_margin)
            if n < config.min_correlation_samples or order is None or ordered_by_ranges(
                    _range(model, a, name), _range(model, b, name), settings.order_margin):
                continue
            larger = order == (a, b)  # b is the larger
            chance = order_chance(2, n)  # a pair, ordered alike in n demonstrations
            if chance > settings.order_p_value:
                needed = next(m for m in itertools.count(n + 1)
                              if order_chance(2, m) <= settings.order_p_value)
                yield (f"{b}'s {name} was {'larger' if larger else 'smaller'} than {a}'s in all "
                       f"{n} demonstrations, which chance does one time in {round(1 / chance)}, "
                       f"so no ordering was learned: if the order matters, show "
                       f"{needed - n} more")


def _range(model: TaskModel, group: str, name: str) -> tuple[float, float] | None:
    """A group's learned range of an attribute, or None when it has none."""
    domain = next((d for d in model.group(group).domains if d.attribute == name), None)
    return None if domain is None else domain.value_range()


def _varying_values(model: TaskModel, group: str, name: str) -> np.ndarray | None:
    """A group's values of an attribute, or None when one is missing or they never varied
    (its range holds such a group: the learner never orders it)."""
    values = model.group(group).evidence.get("values", {}).get(name)
    if values is None or any(v is None for v in values):
        return None
    array = np.asarray(values, dtype=float)
    return array if varies(array, model.config) else None


def _fumble_warnings(demonstrations: DemonstrationSet, config: LearningConfig) -> list[str]:
    keep_all = dataclasses.replace(config, regrasp=False)
    warnings = []
    for i, demo in enumerate(demonstrations.demonstrations):
        for release, grasp in fumbles(reduce_demonstration(demo, i, keep_all)):
            warnings.append(f"demonstration '{demo.name}', keyframes {release.keyframe + 1} and "
                            f"{grasp.keyframe + 1}: {release.actor} was put down and picked up "
                            "again at once; both keyframes were dropped as a fumbled grasp")
    return warnings


def _settled_by_agreement(model: TaskModel) -> dict[str, set[int]]:
    """Per group, the demonstrations where it took its object by the others' agreement
    (adopted, overruled or reconsidered in its evidence) rather than as recorded."""
    settled: dict[str, set[int]] = {}
    for name in model.groups:
        evidence = model.group(name).evidence
        marks = [evidence.get(key, ()) for key in ("adopted", "overruled", "reconsidered")]
        settled[name] = {i for mark in marks for i, value in enumerate(mark) if value}
    return settled


def _adopted_warnings(model: TaskModel) -> list[str]:
    warnings = []
    for name in model.keyframe_groups:
        evidence = model.group(name).evidence
        n = len(evidence.get("demonstrations", ()))
        for demo, keyframe, actor, obj, relation, adopted, reconsidered, overruled in zip(
                evidence.get("demonstrations", ()), evidence.get("keyframes", ()),
                evidence.get("actors", ()), evidence.get("objects", ()),
                evidence.get("relations", ()), evidence.get("adopted", (False,) * n),
                evidence.get("reconsidered", (False,) * n),
                evidence.get("overruled", (None,) * n)):
            if adopted:
                others = sum(1 for a in evidence["adopted"] if not a)
                warnings.append(f"demonstration '{demo}', keyframe {keyframe}: {actor} was "
                                f"released away from every object; {name} takes it as "
                                f"{relation.replace('_', ' ')} {obj}, the object within "
                                "reach most like the others' references, "
                                f"as {others} of {len(evidence['adopted'])} demonstrations "
                                "released it onto or next to one")
            if overruled:
                recorded, before = overruled
                agreeing = sum(1 for r in evidence["relations"] if r == relation) - 1
                warnings.append(f"demonstration '{demo}', keyframe {keyframe}: {actor} was "
                                f"released {recorded.replace('_', ' ')} {before}; {name} takes "
                                f"it as {relation.replace('_', ' ')} {obj}, the object within "
                                "reach most like the others' references, as "
                                f"{agreeing} of {n} demonstrations released it "
                                f"{relation.replace('_', ' ')} one")
            if reconsidered:
                warnings.append(f"demonstration '{demo}', keyframe {keyframe}: {actor} was "
                                f"released next to several objects; {name} takes it as next "
                                f"to {obj}, the one most like the other demonstrations' "
                                "references, not the nearest")
    names = model.demonstration_names
    for name in model.object_groups:
        group = model.group(name)
        adopted = group.evidence.get("adopted", ()) if group.role == "situational" else ()
        for demo, obj, taken in zip(names, group.evidence.get("objects", ()), adopted):
            if taken:
                relation = str(group.relation).replace("_", " ")
                where = {"on": "under", "has": "on"}.get(relation, relation)
                warnings.append(f"demonstration '{demo}': no object stood {where} "
                                f"{group.anchor}'s object; {name} takes {obj}, the object "
                                "within reach sharing the others' value, as "
                                f"{sum(1 for a in adopted if not a)} of {len(adopted)} "
                                "demonstrations showed one")
    return warnings


def learning_report(model: TaskModel,
                    demonstrations: DemonstrationSet | None = None) -> LearningReport:
    """The report of a model, learned (when given) from ``demonstrations``."""
    n = len(model.demonstration_names)
    settled = _settled_by_agreement(model)
    support = {c.id: n - len(set().union(*(settled[g] for g in c.groups)))
               for c in model.constraints()}
    suggestions = [s for c in model.constraints() if (s := c.suggestion(n)) is not None]
    suggestions += _orderings_left_to_chance(model)
    warnings = _adopted_warnings(model)
    if demonstrations is not None:
        warnings += _fumble_warnings(demonstrations, model.config)
    return LearningReport(n, support, tuple(warnings), tuple(suggestions),
                          doubtful=len(model.doubtful))
