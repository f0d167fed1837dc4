"""Attribute constraints per group and between groups (section 3.5).

Values are read in the first keyframe of each demonstration: that is the
scene a robot will see when it reproduces the task, so it is what selection
must match (an attribute the demonstration changes later, such as a glass
being filled, is the group's effect, not its precondition).

* **Unary, discrete** (Eq. 11): the same value in every demonstration fixes it.
* **Unary, continuous**: a standard deviation below ``w_max`` gives a range,
  mean +- 2 sigma (or the observed min-max), never narrower than the floor.
* **Equality** (Eq. 12-13): an attribute fixed in neither group but equal
  between the two within every demonstration. Equalities on one attribute are
  merged into chains (c2-c4-c6) kept as consecutive pairs.
* **Linear** (Eq. 14): |Pearson r| >= threshold across demonstrations gives
  a = X*b + Y by least squares, b the earlier group. Of the correlated pairs,
  each later group is linked to its nearest earlier correlated group that
  is not already linked to it through the relations kept so far, so a chain
  c2-c4-c6 keeps c2-c4 and c4-c6 but not c2-c6 (section 5.2).
  An attribute whose values span no more than ``continuous_change_tolerance``
  has zero variance and correlates with nothing.
* **Identity**: groups whose objects are the same in every demonstration are
  one object; groups whose objects always differ are different objects.
  No attribute constraint is learned between groups that are one object.

Any missing value leaves the attribute unconstrained for that group.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import combinations

import networkx as nx
import numpy as np

from ..config import LearningConfig
from ..model.constraints import (
    DistinctObject,
    EqualityChain,
    LinearRelation,
    ObjectConstraint,
    PairConstraint,
    RangeDomain,
    SameObject,
    ValueDomain,
)

__all__ = [
    "Observations",
    "unary_constraints",
    "identity_constraints",
    "equality_constraints",
    "linear_constraints",
]

#: group -> attribute -> one value per demonstration (None when missing)
Observations = Mapping[str, Mapping[str, tuple]]


def _complete(values: tuple) -> bool:
    return all(v is not None for v in values)


def _std(values: np.ndarray, config: LearningConfig) -> float:
    return float(values.std(ddof=config.std_ddof)) if values.size > config.std_ddof else 0.0


def _range(array: np.ndarray, mean: float, std: float,
           config: LearningConfig) -> tuple[float, float]:
    """The admitted range by the configured rule, widened to the floor only when narrower.

    The ends are computed directly (not rebuilt as centre +- half-width) so
    that an observed minimum or maximum is stored as the very float observed:
    a value lying exactly on it then passes the inclusive bound.
    """
    if config.range_rule == "two_sigma":
        low, high = mean - config.range_sigmas * std, mean + config.range_sigmas * std
    else:
        low, high = float(array.min()), float(array.max())
    if (high - low) / 2.0 < config.range_floor:
        centre = (low + high) / 2.0
        low, high = centre - config.range_floor, centre + config.range_floor
    return low, high


def _continuous_unary(group: str, name: str, values: tuple,
                      config: LearningConfig) -> RangeDomain | None:
    array = np.asarray(values, dtype=float)
    mean, std = float(array.mean()), _std(array, config)
    if not std < config.w_max:
        return None
    low, high = _range(array, mean, std, config)
    return RangeDomain(groups=(group,), attribute=name, low=low, high=high, mean=mean,
                       std=std, values=values)


def unary_constraints(observations: Observations, schema: Mapping[str, str],
                      config: LearningConfig) -> list[ObjectConstraint]:
    """Per-group attribute domains, in group and schema order."""
    found: list[ObjectConstraint] = []
    for group, table in observations.items():
        for name, kind in schema.items():
            values = table[name]
            if not _complete(values):
                continue
            if kind == "discrete":
                if len(set(values)) == 1 and len({type(v) for v in values}) == 1:
                    found.append(ValueDomain(groups=(group,), attribute=name, value=values[0],
                                             values=values))
            else:
                constraint = _continuous_unary(group, name, values, config)
                if constraint is not None:
                    found.append(constraint)
    return found


def identity_constraints(objects: Mapping[str, tuple[str, ...]]) -> list[PairConstraint]:
    """Same-object and distinct-object relations between every two groups."""
    found: list[PairConstraint] = []
    for a, b in combinations(objects, 2):
        pairs = tuple(zip(objects[a], objects[b]))
        same = [x == y for x, y in pairs]
        evidence = {"objects": [list(p) for p in pairs]}
        if all(same):
            found.append(SameObject(groups=(a, b), evidence=evidence))
        elif not any(same):
            found.append(DistinctObject(groups=(a, b), evidence=evidence))
    return found


def _one_object(identities: Sequence[PairConstraint]) -> set[frozenset[str]]:
    return {frozenset(c.groups) for c in identities if isinstance(c, SameObject)}


def equality_constraints(observations: Observations, schema: Mapping[str, str],
                         unary: Sequence[ObjectConstraint],
                         identities: Sequence[PairConstraint]) -> list[EqualityChain]:
    """Discrete equalities between groups, merged into chains per attribute."""
    fixed = {(c.group, c.attribute) for c in unary if isinstance(c, ValueDomain)}
    one_object = _one_object(identities)
    order = list(observations)
    found = []
    for name in (n for n, kind in schema.items() if kind == "discrete"):
        graph = nx.Graph()
        for a, b in combinations(order, 2):
            va, vb = observations[a][name], observations[b][name]
            if ((a, name) in fixed or (b, name) in fixed or frozenset((a, b)) in one_object
                    or not _complete(va) or not _complete(vb)):
                continue
            if all(x == y and type(x) is type(y) for x, y in zip(va, vb)):
                graph.add_edge(a, b)
        for component in sorted(nx.connected_components(graph), key=lambda c: min(map(order.index, c))):
            chain = tuple(sorted(component, key=order.index))
            for a, b in zip(chain, chain[1:]):
                found.append(EqualityChain(groups=(a, b), attribute=name, chain=chain,
                                           evidence={"values": list(observations[a][name])}))
    return found


def _varies(values: np.ndarray, config: LearningConfig) -> bool:
    return float(np.ptp(values)) > config.continuous_change_tolerance


def _fit(name: str, b: str, a: str, vb: np.ndarray, va: np.ndarray, r: float,
         config: LearningConfig) -> LinearRelation:
    design = np.column_stack([vb, np.ones_like(vb)])
    (slope, intercept), *_ = np.linalg.lstsq(design, va, rcond=None)
    residuals = va - (slope * vb + intercept)
    rms = float(np.sqrt(np.mean(residuals ** 2)))
    tolerance = max(config.linear_tolerance_floor, config.linear_tolerance_sigmas * rms)
    return LinearRelation(groups=(b, a), attribute=name, slope=float(slope),
                          intercept=float(intercept), tolerance=tolerance, correlation=r,
                          evidence={"independent": vb.tolist(), "dependent": va.tolist()})


def linear_constraints(observations: Observations, schema: Mapping[str, str],
                       identities: Sequence[PairConstraint],
                       config: LearningConfig) -> list[LinearRelation]:
    """Linear relations of continuous attributes between groups (Eq. 14)."""
    one_object = _one_object(identities)
    order = list(observations)
    found = []
    for name in (n for n, kind in schema.items() if kind == "continuous"):
        usable = {g: np.asarray(observations[g][name], dtype=float) for g in order
                  if _complete(observations[g][name])
                  and len(observations[g][name]) >= config.min_correlation_samples}
        usable = {g: v for g, v in usable.items() if _varies(v, config)}
        kept = nx.Graph()
        for a in (g for g in order if g in usable):
            for b in reversed([g for g in order[:order.index(a)] if g in usable]):
                if frozenset((a, b)) in one_object:
                    continue
                r = float(np.corrcoef(usable[b], usable[a])[0, 1])
                if abs(r) < config.correlation_threshold:
                    continue
                if kept.has_node(a) and kept.has_node(b) and nx.has_path(kept, a, b):
                    continue
                kept.add_edge(a, b)
                found.append(_fit(name, b, a, usable[b], usable[a], r, config))
    return found
