"""Attribute constraints per group and between groups (section 3.5).

Values are read in the first keyframe of each demonstration: that is the
scene a robot will see when it reproduces the task, so it is what selection
must match (an attribute the demonstration changes later, such as a glass
being filled, is the group's effect, not its precondition).

* **Unary, discrete** (Eq. 11): the same value in every demonstration fixes it.
* **Unary, continuous**: a standard deviation below ``w_max``, and below
  ``relevance_ratio`` times the attribute's spread over every object of the
  demonstrations (a fruit of 7-8 cm among plates and boxes; not a toy of 3-8 cm
  among toys of 3-8 cm), gives a range:
  a normal tolerance interval for the number of demonstrations (default; from
  four values on, a sample Shapiro-Wilk rejects as not normal gets Chebyshev's
  distribution-free factor instead), the paper's mean +- 2 sigma, or the
  observed min-max; never narrower than the floor.
* **Equality** (Eq. 12-13): an attribute fixed in neither group but equal
  between the two within every demonstration. Equalities on one attribute are
  merged into chains (c2-c4-c6) kept as consecutive pairs.
* **Linear** (Eq. 14): |Pearson r| >= threshold across demonstrations, and r
  significant (p-value at most ``correlation_p_value``), gives a = X*b + Y by
  least squares, b the earlier group. Of the correlated pairs,
  each later group is linked to its nearest earlier correlated group that
  is not already linked to it through the relations kept so far, so a chain
  c2-c4-c6 keeps c2-c4 and c4-c6 but not c2-c6 (section 5.2).
  An attribute whose values span no more than ``continuous_change_tolerance``
  has zero variance and correlates with nothing.
  Its tolerance is a normal tolerance interval of the residuals for n
  demonstrations (``linear_tolerance_rule``), or the paper's 2 x RMS.
* **Order**: a continuous attribute that, in every demonstration, is larger in
  one group than in the other by more than ``order_margin`` gives an ordering
  (a tower of increasing cubes), unless the linear relations tying the two
  groups, tolerances included, already order them so wherever the earlier
  group's value was demonstrated (sorting's exact 1 cm steps do). Orderings
  are kept only where so consistent an order is unlikely by chance
  (``order_p_value``): a chain of k groups ordered alike in n demonstrations
  has chance (k!)^(1 - n) for exchangeable values, so three demonstrations
  order a pair of free sizes by chance (0.25) but not a tower of three (1/36);
  pairs the lines order, and groups whose value never varied (a cube seen at
  one size), count toward the chain.
* **Identity**: groups whose objects are the same in every demonstration are
  one object; groups whose objects always differ are different objects.
  No attribute constraint is learned between groups that are one object.

Any missing value leaves the attribute unconstrained for that group.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from itertools import combinations

import networkx as nx
import numpy as np
from scipy import stats

from ..config import LearningConfig
from ..model.constraints import (
    DistinctObject,
    EqualityChain,
    LinearRelation,
    ObjectConstraint,
    OrderRelation,
    PairConstraint,
    RangeDomain,
    SameObject,
    StoredDomain,
    StoredEdge,
    ValueDomain,
)

__all__ = [
    "Observations",
    "unary_constraints",
    "identity_constraints",
    "equality_constraints",
    "linear_constraints",
    "order_constraints",
    "tolerance_factor",
    "range_factor",
    "ordered_by_ranges",
    "consistent_order",
    "order_chance",
    "varies",
    "correlation_p_value",
]

#: group -> attribute -> one value per demonstration (None when missing)
Observations = Mapping[str, Mapping[str, tuple]]


def _complete(values: tuple) -> bool:
    return all(v is not None for v in values)


def _std(values: np.ndarray, config: LearningConfig) -> float:
    return float(values.std(ddof=config.std_ddof)) if values.size > config.std_ddof else 0.0


def tolerance_factor(n: int, coverage: float, confidence: float,
                     fitted: int = 1) -> float:
    """k of the two-sided normal tolerance interval mean +- k s (Howe 1969).

    With n samples, the interval holds ``coverage`` of the population with the
    given ``confidence``; k is large for few samples (6.97 for n = 3 at 95 %
    and 90 %, the defaults) and tends to the normal quantile (1.96) as n grows.
    ``fitted``: the parameters estimated from the samples (1, the mean; 2 for
    a line's residuals), so that s has n - ``fitted`` degrees of freedom.
    """
    freedom = n - fitted
    if freedom < 1:
        return 0.0  # no spread to scale: the floor decides
    z = stats.norm.ppf((1.0 + coverage) / 2.0)
    chi2 = stats.chi2.ppf(1.0 - confidence, freedom)
    return float(z * np.sqrt(freedom * (1.0 + 1.0 / n) / chi2))


#: Fewest values whose normality is tested: three can only be rejected as a near tie.
NORMALITY_MIN_SAMPLES = 4


def range_factor(array: np.ndarray, config: LearningConfig) -> float:
    """k of a ``"tolerance"`` range mean +- k s for these values.

    Howe's normal k, unless Shapiro-Wilk rejects normality
    (``range_normality_p_value``): then Chebyshev's inequality, which holds for
    any distribution, with sigma at its upper confidence bound, so that the
    range holds ``range_coverage`` of a skewed or lumpy population too (8
    values, seven of one size, give 7.5 instead of 3.3).
    """
    n, coverage, confidence = array.size, config.range_coverage, config.range_confidence
    normal = tolerance_factor(n, coverage, confidence)
    if n < NORMALITY_MIN_SAMPLES or not np.ptp(array) > 0:
        return normal
    if not stats.shapiro(array).pvalue < config.range_normality_p_value:
        return normal
    sigma_bound = np.sqrt((n - 1) / stats.chi2.ppf(1.0 - confidence, n - 1))
    return max(normal, float(np.sqrt((1.0 + 1.0 / n) / (1.0 - coverage)) * sigma_bound))


def correlation_p_value(r: float, n: int) -> float:
    """The two-sided p-value of Pearson's r for n samples (t test, n - 2 degrees of freedom)."""
    if n < 3:
        return 1.0
    if abs(r) >= 1.0:
        return 0.0
    t = abs(r) * np.sqrt((n - 2) / (1.0 - r * r))
    return float(2.0 * stats.t.sf(t, n - 2))


def _range(array: np.ndarray, mean: float, std: float,
           config: LearningConfig) -> tuple[float, float]:
    """The admitted range by the configured rule, widened to the floor only when narrower.

    The ends are computed directly (not rebuilt as centre +- half-width) so
    that an observed minimum or maximum is stored as the very float observed:
    a value lying exactly on it then passes the inclusive bound.
    """
    if config.range_rule == "two_sigma":
        low, high = mean - config.range_sigmas * std, mean + config.range_sigmas * std
    elif config.range_rule == "tolerance":
        k = range_factor(array, config)
        low, high = mean - k * std, mean + k * std
        if array.min() >= 0.0:  # a size, a weight: what was never negative stays so
            low = max(low, 0.0)
    else:
        low, high = float(array.min()), float(array.max())
    if (high - low) / 2.0 < config.range_floor:
        centre = (low + high) / 2.0
        low, high = centre - config.range_floor, centre + config.range_floor
    return low, high


def _continuous_unary(group: str, name: str, values: tuple, config: LearningConfig,
                      spread: float) -> RangeDomain | None:
    config = config.for_attribute(name)
    array = np.asarray(values, dtype=float)
    mean, std = float(array.mean()), _std(array, config)
    if not std < config.w_max:
        return None
    if std > config.continuous_change_tolerance and not std < config.relevance_ratio * spread:
        return None  # the group's values vary as much as the scenes' objects do: it is free
    low, high = _range(array, mean, std, config)
    return RangeDomain(groups=(group,), attribute=name, low=low, high=high, mean=mean,
                       std=std, values=values)


def unary_constraints(observations: Observations, schema: Mapping[str, str],
                      config: LearningConfig,
                      spreads: Mapping[str, float] | None = None) -> list[StoredDomain]:
    """Per-group attribute domains, in group and schema order.

    ``spreads``: per continuous attribute, the standard deviation of its values over
    every object of the demonstrations' first keyframes, against which a group's own
    spread is judged (``relevance_ratio``); none given: every spread counts as infinite.
    """
    found: list[StoredDomain] = []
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
                spread = math.inf if spreads is None else spreads.get(name, math.inf)
                constraint = _continuous_unary(group, name, values, config, spread)
                if constraint is not None:
                    found.append(constraint)
    return found


def identity_constraints(objects: Mapping[str, tuple[str, ...]]) -> list[StoredEdge]:
    """Same-object and distinct-object relations between every two groups."""
    found: list[StoredEdge] = []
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
    return {frozenset(c.groups) for c in identities if c.identity == "same"}


def equality_constraints(observations: Observations, schema: Mapping[str, str],
                         unary: Sequence[ObjectConstraint],
                         identities: Sequence[PairConstraint],
                         config: LearningConfig) -> list[EqualityChain]:
    """Discrete equalities between groups, merged into chains per attribute; one that
    discrete domains imply is kept only with ``config.implied_equalities``."""
    fixed = (set() if config.implied_equalities else
             {(c.group, c.attribute) for c in unary if c.attribute_kind == "discrete"})
    one_object = _one_object(identities)
    order = list(observations)
    found = []
    # by name, not by the files' order of keys: a JSON and a YAML file of the same
    # demonstrations give one model
    for name in sorted(n for n, kind in schema.items() if kind == "discrete"):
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


def varies(values: np.ndarray, config: LearningConfig) -> bool:
    """Whether a group's values of a continuous attribute span more than measurement noise
    (``continuous_change_tolerance``): only then can they be related or ordered."""
    return float(np.ptp(values)) > config.continuous_change_tolerance


def _fit(name: str, b: str, a: str, vb: np.ndarray, va: np.ndarray, r: float,
         config: LearningConfig) -> LinearRelation:
    design = np.column_stack([vb, np.ones_like(vb)])
    (slope, intercept), *_ = np.linalg.lstsq(design, va, rcond=None)
    residuals = va - (slope * vb + intercept)
    if config.linear_tolerance_rule == "tolerance":
        # s with the line's two fitted parameters taken out, scaled for n like a range
        s = float(np.sqrt(np.sum(residuals ** 2) / max(1, va.size - 2)))
        width = s * tolerance_factor(va.size, config.range_coverage,
                                     config.linear_tolerance_confidence, fitted=2)
    else:
        width = config.linear_tolerance_sigmas * float(np.sqrt(np.mean(residuals ** 2)))
    tolerance = max(config.linear_tolerance_floor, width)
    return LinearRelation(groups=(b, a), attribute=name, slope=float(slope),
                          intercept=float(intercept), tolerance=tolerance, correlation=r,
                          evidence={"independent": vb.tolist(), "dependent": va.tolist()})


def _varying(observations: Observations, name: str,
             config: LearningConfig) -> dict[str, np.ndarray]:
    """Group -> values of a continuous attribute, for the groups where it is known in every
    demonstration, seen often enough to relate, and varies beyond measurement noise."""
    usable = {g: np.asarray(values[name], dtype=float) for g, values in observations.items()
              if _complete(values[name]) and len(values[name]) >= config.min_correlation_samples}
    return {g: v for g, v in usable.items() if varies(v, config)}


def _continuous_pairs(observations: Observations, schema: Mapping[str, str],
                      identities: Sequence[PairConstraint], config: LearningConfig
                      ) -> Iterator[tuple[str, LearningConfig, dict[str, np.ndarray],
                                          Iterator[tuple[str, str]]]]:
    """Per continuous attribute: its settings, its usable values per group, and the group
    pairs to relate, each later group ``a`` with its earlier groups ``b`` nearest first,
    leaving out pairs that are one object."""
    one_object = _one_object(identities)
    order = list(observations)
    for name in (n for n, kind in schema.items() if kind == "continuous"):
        settings = config.for_attribute(name)
        usable = _varying(observations, name, settings)
        pairs = ((a, b) for a in order if a in usable
                 for b in reversed([g for g in order[:order.index(a)] if g in usable])
                 if frozenset((a, b)) not in one_object)
        yield name, settings, usable, pairs


def linear_constraints(observations: Observations, schema: Mapping[str, str],
                       identities: Sequence[PairConstraint],
                       config: LearningConfig) -> list[LinearRelation]:
    """Linear relations of continuous attributes between groups (Eq. 14)."""
    found = []
    for name, settings, usable, pairs in _continuous_pairs(observations, schema, identities,
                                                           config):
        kept = nx.Graph()
        for a, b in pairs:
            r = float(np.corrcoef(usable[b], usable[a])[0, 1])
            if (abs(r) < settings.correlation_threshold
                    or correlation_p_value(r, usable[a].size) > settings.correlation_p_value):
                continue
            if kept.has_node(a) and kept.has_node(b) and nx.has_path(kept, a, b):
                continue
            kept.add_edge(a, b)
            found.append(_fit(name, b, a, usable[b], usable[a], r, settings))
    return found


def _composed(tied: nx.Graph, b: str, a: str) -> tuple[float, float, float] | None:
    """The linear relations on the path from b to a composed: a = X*b + Y within T."""
    if not (tied.has_node(a) and tied.has_node(b) and nx.has_path(tied, b, a)):
        return None
    slope, intercept, tolerance = 1.0, 0.0, 0.0
    path = nx.shortest_path(tied, b, a)
    for u, v in zip(path, path[1:]):
        c = tied.edges[u, v]["relation"]
        if c.groups == (u, v):  # v = X u + Y +- T
            x, y, t = c.slope, c.intercept, c.tolerance
        else:  # u = X v + Y +- T, so v = (u - Y) / X +- T / |X|
            if c.slope == 0.0:
                return None
            x, y, t = 1.0 / c.slope, -c.intercept / c.slope, c.tolerance / abs(c.slope)
        slope, intercept, tolerance = x * slope, x * intercept + y, abs(x) * tolerance + t
    return slope, intercept, tolerance


def _implied(tied: nx.Graph, b: str, a: str, values_b: np.ndarray, a_larger: bool,
             margin: float) -> bool:
    """Whether the linear relations tying a to b already order them by more than
    ``margin`` wherever b took its demonstrated values (so an ordering says nothing more)."""
    composed = _composed(tied, b, a)
    if composed is None:
        return False
    slope, intercept, tolerance = composed
    ends = np.array([values_b.min(), values_b.max()])  # the band is linear in b
    if a_larger:
        return bool((slope * ends + intercept - tolerance - ends > margin).all())
    return bool((ends - (slope * ends + intercept + tolerance) > margin).all())


def order_constraints(observations: Observations, schema: Mapping[str, str],
                      identities: Sequence[PairConstraint], linear: Sequence[LinearRelation],
                      config: LearningConfig,
                      unary: Sequence[ObjectConstraint] = ()) -> list[OrderRelation]:
    """Orderings of continuous attributes between groups, where linear relations do not
    already order them.

    Two groups are ordered when, in every demonstration, the later group's value exceeds
    (or falls short of) the earlier one's by more than ``config.order_margin``, unless a
    chain of linear relations ties them and, tolerances included, orders them so over the
    earlier group's demonstrated values (then it says as much already; a loose fit of a
    tower's sizes does not). Each
    later group is linked to its nearest earlier ordered group that the orderings kept
    so far do not already order it with (c2 < c4 < c6 keeps c2-c4 and c4-c6). The
    orderings of groups whose order the demonstrations could show by chance
    (``config.order_p_value``, :func:`_beyond_chance`) are dropped.
    """
    found = []
    for name, settings, usable, pairs in _continuous_pairs(observations, schema, identities,
                                                           config):
        tied = nx.Graph()  # linear chains, each edge holding its relation
        for c in linear:
            if c.attribute == name:
                tied.add_edge(*c.groups, relation=c)
        smaller_first = nx.DiGraph()  # an edge from the smaller group's value to the larger's
        ordered: list[OrderRelation] = []
        for a, b in pairs:
            order = consistent_order(b, a, usable[b], usable[a], settings.order_margin)
            if order is None:
                continue
            small, large = order
            if _implied(tied, b, a, usable[b], large == a, settings.order_margin):
                smaller_first.add_edge(small, large)  # no constraint, but part of the order
                continue
            if (smaller_first.has_node(small) and smaller_first.has_node(large)
                    and nx.has_path(smaller_first, small, large)):
                continue
            smaller_first.add_edge(small, large)
            ordered.append(OrderRelation(
                groups=(b, a), attribute=name, larger=bool(large == a),
                margin=settings.order_margin,
                evidence={"source": usable[b].tolist(), "target": usable[a].tolist()}))
        _add_fixed_sizes(smaller_first, observations, name, identities, unary, settings)
        demonstrations = len(next(iter(usable.values()))) if usable else 0
        found += _beyond_chance(ordered, smaller_first, demonstrations, settings.order_p_value)
    return found


def _add_fixed_sizes(smaller_first: nx.DiGraph, observations: Observations, name: str,
                     identities: Sequence[PairConstraint], unary: Sequence[ObjectConstraint],
                     settings: LearningConfig) -> None:
    """Add to the order the chance test judges the groups whose value never varied (a tower's
    cube seen at one size: no ordering of its own, its range holds it), where every
    demonstration ordered them alike with another group whose range overlaps theirs (a
    30 cm table under 3-7 cm toys is ordered by the ranges, not by the demonstrations)."""
    ranges = {c.group: bounds for c in unary
              if c.attribute == name and (bounds := c.value_range()) is not None}
    complete = {g: np.asarray(v[name], dtype=float) for g, v in observations.items()
                if _complete(v[name]) and len(v[name]) >= settings.min_correlation_samples}
    fixed = [g for g, v in complete.items() if not varies(v, settings)]
    one_object = _one_object(identities)
    for a in fixed:
        for b in complete:
            if b == a or frozenset((a, b)) in one_object or ordered_by_ranges(
                    ranges.get(a), ranges.get(b), settings.order_margin):
                continue
            order = consistent_order(a, b, complete[a], complete[b], settings.order_margin)
            if order is not None:
                smaller_first.add_edge(*order)


def consistent_order(a: str, b: str, values_a: np.ndarray, values_b: np.ndarray,
                     margin: float) -> tuple[str, str] | None:
    """(smaller, larger) when every demonstration shows one of the two groups' values
    larger than the other's by more than ``margin``; None otherwise."""
    lead = np.asarray(values_b, dtype=float) - np.asarray(values_a, dtype=float)
    if (lead > margin).all():
        return a, b
    if (lead < -margin).all():
        return b, a
    return None


def ordered_by_ranges(range_a: tuple[float, float] | None, range_b: tuple[float, float] | None,
                      margin: float) -> bool:
    """Whether two groups' learned ranges (low, high; None: none) order them already."""
    if range_a is None or range_b is None:
        return False
    return range_b[0] > range_a[1] + margin or range_b[1] < range_a[0] - margin


def _beyond_chance(ordered: list[OrderRelation], smaller_first: nx.DiGraph, n: int,
                   limit: float) -> list[OrderRelation]:
    """The orderings among groups whose order n demonstrations show beyond chance.

    Were the values of k groups exchangeable, n demonstrations would all show one order of
    them with probability (k!)^(1 - n): one pair in three demonstrations 0.25, a chain of
    three 1/36. Each set of groups that orderings and ordering lines connect is judged by
    its longest chain (a lower bound on the evidence of a partial order).
    """
    kept: set[str] = set()
    for component in nx.weakly_connected_components(smaller_first):
        chain = nx.dag_longest_path_length(smaller_first.subgraph(component)) + 1
        if order_chance(chain, n) <= limit:
            kept |= component
    return [c for c in ordered if c.source in kept]


def order_chance(chain: int, n: int) -> float:
    """The chance that n demonstrations all show one order of ``chain`` groups whose values
    are exchangeable: (chain!)^(1 - n)."""
    return float(math.factorial(chain)) ** (1 - n)
