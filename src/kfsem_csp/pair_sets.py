"""Which object pairs a pairwise constraint allows, without an N x N table.

Two shapes cover every learned pair kind, each in O(N + allowed pairs) memory:

* :class:`SparsePairs`: the allowed pairs listed (spatial relations: a k-d tree finds the
  few objects near each object);
* :class:`KeyIntervals`: every target object has an integer key and every source object
  an interval of keys it accepts. Equal discrete values are the interval [code, code];
  a linear relation or an ordering of a continuous attribute is an interval of ranks
  among the sorted values, found with the kind's own float test (:func:`first_true`),
  so it allows exactly the pairs the test allows.

Both narrow candidates (arc consistency), count and list the pairs among candidates and
give a dense mask for the few places that want one (explanations, the reference filter).
numpy only: learning and the solver-free checks use it too.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["PairSet", "SparsePairs", "KeyIntervals", "Filtered", "conjunction", "first_true",
           "value_ranks", "per_object", "MAX_LISTED"]

#: Most pairs :func:`conjunction` lists to intersect parts it cannot fold into key
#: intervals (a spatial relation, a part read backwards, intervals over two attributes).
MAX_LISTED = 4_000_000


def _sorted_unique(values: np.ndarray) -> np.ndarray:
    return np.unique(np.asarray(values, dtype=np.int64))


def _among(values: np.ndarray, members: np.ndarray) -> np.ndarray:
    """Elementwise: is each (non-negative) value one of ``members``? A lookup table over the
    object indices instead of ``np.isin``'s sort."""
    size = int(max(values.max(initial=-1), members.max(initial=-1))) + 1
    table = np.zeros(size, dtype=bool)
    table[members] = True
    return table[values]


def _flat(sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """One integer per pair, ordered as (source, target): both below 2**31."""
    return np.asarray(sources, dtype=np.int64) << 31 | np.asarray(targets, dtype=np.int64)


def _spans(start: np.ndarray, stop: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every position of the ranges [start[k], stop[k]), with k for each."""
    lengths = np.maximum(stop - start, 0)
    which = np.repeat(np.arange(start.size), lengths)
    offsets = np.arange(lengths.sum()) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    return which, np.repeat(start, lengths) + offsets


@dataclass(frozen=True, eq=False)
class SparsePairs:
    """Allowed (source object, target object) pairs, listed; sorted by source, then target."""

    sources: np.ndarray
    targets: np.ndarray

    @classmethod
    def of(cls, sources: np.ndarray, targets: np.ndarray) -> SparsePairs:
        sources = np.asarray(sources, dtype=np.int64)
        targets = np.asarray(targets, dtype=np.int64)
        order = np.lexsort((targets, sources))
        return cls(sources[order], targets[order])

    def pairs(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The allowed pairs with the source among ``rows`` and the target among ``cols``."""
        keep = _among(self.sources, rows) & _among(self.targets, cols)
        return self.sources[keep], self.targets[keep]

    def count(self, rows: np.ndarray, cols: np.ndarray) -> int:
        return int(self.pairs(rows, cols)[0].size)

    def contains(self, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Elementwise: is (sources[k], targets[k]) allowed?"""
        flat, wanted = _flat(self.sources, self.targets), _flat(sources, targets)
        if flat.size == 0:
            return np.zeros(wanted.shape, dtype=bool)
        return flat[np.minimum(np.searchsorted(flat, wanted), flat.size - 1)] == wanted

    def partners(self, sources: np.ndarray, cols: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """For each of ``sources`` (any order, repeats allowed), its partners among
        ``cols``: (position in ``sources``, partner object) pairs."""
        start = np.searchsorted(self.sources, sources, side="left")
        stop = np.searchsorted(self.sources, sources, side="right")
        which, offsets = _spans(start, stop)
        partners = self.targets[offsets]
        keep = _among(partners, cols)
        return which[keep], partners[keep]

    def count_partners(self, sources: np.ndarray, cols: np.ndarray) -> int:
        """How many pairs :meth:`partners` would list."""
        return int(self.partners(sources, cols)[0].size)

    def reversed(self) -> SparsePairs:
        """The same pairs with source and target swapped."""
        return SparsePairs.of(self.targets, self.sources)

    def narrow(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows and columns that keep a partner among the other side's candidates."""
        a, b = self.pairs(rows, cols)
        return rows[_among(rows, a)], cols[_among(cols, b)]

    def dense(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(len(rows), len(cols)) mask; rows and cols sorted object indices."""
        mask = np.zeros((rows.size, cols.size), dtype=bool)
        a, b = self.pairs(rows, cols)
        mask[np.searchsorted(rows, a), np.searchsorted(cols, b)] = True
        return mask


@dataclass(frozen=True, eq=False)
class KeyIntervals:
    """Source object ``i`` accepts target object ``j`` when ``low[i] <= key[j] <= high[i]``.

    Arrays are over all N objects; a target with no key has ``key`` -1, which no
    interval holds: a source's ``low`` is 0 or more, or its bounds are both -2 (a
    source with no value accepts nothing). ``key_name``
    and ``bound_name`` name what the arrays hold (``"code:color"``, ``"rank:size"``,
    ``"linear:c2-c4:size"``), so an encoder can share one variable between constraints
    that read the same array of the same group; equal names mean equal arrays.
    ``low is high`` for a single key (equality), which an encoder may use too.
    """

    key: np.ndarray
    low: np.ndarray
    high: np.ndarray
    key_name: str
    bound_name: str

    def _ranges(self, rows: np.ndarray, cols: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """cols sorted by key (keyless ones dropped), and each row's [start, stop) in it."""
        keys = self.key[cols]
        keep = keys >= 0
        order = np.argsort(keys[keep], kind="stable")
        by_key = cols[keep][order]
        sorted_keys = keys[keep][order]
        start = np.searchsorted(sorted_keys, self.low[rows], side="left")
        stop = np.searchsorted(sorted_keys, self.high[rows], side="right")
        return by_key, start, np.maximum(start, stop)

    def count(self, rows: np.ndarray, cols: np.ndarray) -> int:
        _, start, stop = self._ranges(rows, cols)
        return int((stop - start).sum())

    def contains(self, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Elementwise: is (sources[k], targets[k]) allowed?"""
        keys = self.key[targets]
        return (self.low[sources] <= keys) & (keys <= self.high[sources]) & (keys >= 0)

    def pairs(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The allowed pairs among rows x cols, sorted by source, then target."""
        which, partners = self.partners(rows, cols)
        listed = SparsePairs.of(rows[which], partners)
        return listed.sources, listed.targets

    def partners(self, sources: np.ndarray, cols: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """For each of ``sources`` (any order, repeats allowed), its partners among the
        sorted ``cols``: (position in ``sources``, partner object) pairs."""
        by_key, start, stop = self._ranges(sources, cols)
        which, offsets = _spans(start, stop)
        return which, by_key[offsets]

    def count_partners(self, sources: np.ndarray, cols: np.ndarray) -> int:
        """How many pairs :meth:`partners` would list."""
        _, start, stop = self._ranges(sources, cols)
        return int((stop - start).sum())

    def narrow(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if rows.size == 1 or cols.size == 1:  # one side chosen (a search step): no sorting
            return self._narrow_to_one(rows, cols)
        if rows.size == 0 or cols.size == 0:
            return rows[:0], cols[:0]
        if self.low is self.high:
            return self._narrow_equal(rows, cols)
        by_key, start, stop = self._ranges(rows, cols)
        length = by_key.size + 1
        opened = np.bincount(start, minlength=length) - np.bincount(stop, minlength=length)
        reached = np.cumsum(opened[:-1]) > 0
        return rows[stop > start], np.sort(by_key[reached])

    def _narrow_equal(self, rows: np.ndarray, cols: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`narrow` for a single key per source (codes): which codes each side holds,
        by table lookup instead of sorting. Shifted by one so that slot 0 takes every
        "no value" (key -1, bound -2) and matches nothing."""
        keys, codes = self.key[cols] + 1, np.maximum(self.low[rows] + 1, 0)
        size = int(max(keys.max(), codes.max())) + 1
        wanted, offered = np.zeros(size, dtype=bool), np.zeros(size, dtype=bool)
        wanted[codes], offered[keys] = True, True
        wanted[0] = offered[0] = False
        return rows[offered[codes]], cols[wanted[keys]]

    def _narrow_to_one(self, rows: np.ndarray, cols: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`narrow` when one side holds a single object, by a direct comparison."""
        if rows.size == 1:
            keys = self.key[cols]
            row = int(rows[0])
            kept = cols[(self.low[row] <= keys) & (keys <= self.high[row]) & (keys >= 0)]
            return (rows if kept.size else rows[:0]), kept
        key = self.key[int(cols[0])]
        kept = rows[(self.low[rows] <= key) & (key <= self.high[rows]) & (key >= 0)]
        return kept, (cols if kept.size else cols[:0])

    def dense(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        keys = self.key[cols][None, :]
        return ((self.low[rows][:, None] <= keys) & (keys <= self.high[rows][:, None])
                & (keys >= 0))


@dataclass(frozen=True, eq=False)
class Filtered:
    """Key intervals further filtered by parts that could be neither folded into them nor
    listed (more than :data:`MAX_LISTED` pairs): exact for listing and testing pairs, while
    :meth:`narrow` narrows by each part in turn (sound, perhaps weaker than the whole)."""

    primary: KeyIntervals
    filters: tuple[tuple[PairSet, bool], ...]  # (part, read backwards)

    def contains(self, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
        return (self.primary.contains(sources, targets)
                & _allowed_by_all(self.filters, sources, targets))

    def partners(self, sources: np.ndarray, cols: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        which, partners = self.primary.partners(sources, cols)
        keep = self.contains(sources[which], partners)
        return which[keep], partners[keep]

    def count_partners(self, sources: np.ndarray, cols: np.ndarray) -> int:
        return self.primary.count_partners(sources, cols)  # an upper bound, as a budget wants

    def pairs(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        which, partners = self.partners(rows, cols)
        listed = SparsePairs.of(rows[which], partners)
        return listed.sources, listed.targets

    def count(self, rows: np.ndarray, cols: np.ndarray) -> int:
        return int(self.pairs(rows, cols)[0].size)

    def narrow(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rows, cols = self.primary.narrow(rows, cols)
        for part, backwards in self.filters:
            if backwards:
                cols, rows = part.narrow(cols, rows)
            else:
                rows, cols = part.narrow(rows, cols)
        return rows, cols

    def dense(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        mask = self.primary.dense(rows, cols)
        for part, backwards in self.filters:
            mask &= part.dense(cols, rows).T if backwards else part.dense(rows, cols)
        return mask


PairSet = SparsePairs | KeyIntervals | Filtered


def conjunction(parts: Sequence[tuple[PairSet, bool]], rows: np.ndarray,
                cols: np.ndarray) -> PairSet:
    """The pairs every part allows, with the source among ``rows`` and the target among
    ``cols``: one pair set for all the constraints between two groups.

    ``parts``: (pair set, read backwards), backwards for a constraint whose source is the
    other group. Forward key intervals fold into one: equal values into one code per
    combination of values, intervals over the same key intersected, one interval over
    another key kept within each code (``code * span + rank``), so narrowing stays exact
    and O(N log N). Whatever cannot be folded (listed pairs, a part read backwards, a
    second interval key) filters the pairs listed from the rest, while they are at most
    :data:`MAX_LISTED`; past that, :class:`Filtered`.
    """
    forward = [part for part, backwards in parts if isinstance(part, KeyIntervals) and not backwards]
    others = [(part, backwards) for part, backwards in parts
              if not (isinstance(part, KeyIntervals) and not backwards)]
    folded, unfolded = _folded(forward)
    others += [(part, False) for part in unfolded]
    listed = next((k for k, (part, _) in enumerate(others) if isinstance(part, SparsePairs)), None)
    if not others:
        assert folded is not None
        return folded
    if listed is not None:
        base, backwards = others.pop(listed)
        assert isinstance(base, SparsePairs)
        base = base.reversed() if backwards else base
        sources, targets = base.pairs(rows, cols)
        rest = others + ([(folded, False)] if folded is not None else [])
        return _filtered_list(sources, targets, rest)
    if folded is None:  # only backwards key intervals: list the first, read the right way
        first, _ = others.pop(0)
        listed_first = _listed_backwards(first, rows, cols)
        if listed_first is None:
            assert isinstance(first, KeyIntervals)
            return Filtered(_everything(first.key.size), ((first, True), *others))
        return _filtered_list(*listed_first, others)
    if folded.count(rows, cols) <= MAX_LISTED:
        return _filtered_list(*folded.pairs(rows, cols), others)
    return Filtered(folded, tuple(others))


def _allowed_by_all(parts: Sequence[tuple[PairSet, bool]], sources: np.ndarray,
                    targets: np.ndarray) -> np.ndarray:
    """Elementwise: does every part (read backwards where marked) allow the pair?"""
    keep = np.ones(sources.size, dtype=bool)
    for part, backwards in parts:
        keep &= part.contains(targets, sources) if backwards else part.contains(sources, targets)
    return keep


def _filtered_list(sources: np.ndarray, targets: np.ndarray,
                   rest: Sequence[tuple[PairSet, bool]]) -> SparsePairs:
    keep = _allowed_by_all(rest, sources, targets)
    return SparsePairs(sources[keep], targets[keep])


def _listed_backwards(part: PairSet, rows: np.ndarray, cols: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray] | None:
    """The pairs of a part read backwards, as (source, target), when few enough to list."""
    if part.count(cols, rows) > MAX_LISTED:
        return None
    targets, sources = part.pairs(cols, rows)
    listed = SparsePairs.of(sources, targets)
    return listed.sources, listed.targets


def _everything(size: int) -> KeyIntervals:
    """Key intervals over ``size`` objects allowing every pair (every key 0, every
    interval [0, 0])."""
    zeros = np.zeros(size, dtype=np.int64)
    return KeyIntervals(zeros, zeros, zeros, "everything", "everything")


def _folded(parts: Sequence[KeyIntervals]) -> tuple[KeyIntervals | None, list[KeyIntervals]]:
    """Forward key intervals folded into one where they can be, and those that cannot."""
    if len(parts) <= 1:
        return (parts[0] if parts else None), []
    equal = [p for p in parts if p.low is p.high]
    by_key: dict[str, KeyIntervals] = {}
    for part in (p for p in parts if p.low is not p.high):
        known = by_key.get(part.key_name)
        by_key[part.key_name] = part if known is None else KeyIntervals(
            part.key, np.maximum(known.low, part.low), np.minimum(known.high, part.high),
            part.key_name, f"{known.bound_name}&{part.bound_name}")
    intervals = sorted(by_key.values(), key=lambda p: p.key_name)
    codes = _codes(equal) if equal else None
    if codes is None:
        return intervals[0], intervals[1:]
    if not intervals:
        return codes, []
    return _within_codes(codes, intervals[0]), intervals[1:]


def _codes(parts: Sequence[KeyIntervals]) -> KeyIntervals:
    """Equal-value parts as one: a code per combination of values (-1 / -2: none)."""
    if len(parts) == 1:
        return parts[0]
    keys = np.column_stack([p.key for p in parts])
    bounds = np.column_stack([p.low for p in parts])
    has_key, has_bound = (keys >= 0).all(axis=1), (bounds >= 0).all(axis=1)
    both = np.concatenate([keys[has_key], bounds[has_bound]])
    _, inverse = np.unique(_one_number_per_row(both), return_inverse=True)
    key = np.full(keys.shape[0], -1, dtype=np.int64)
    bound = np.full(bounds.shape[0], -2, dtype=np.int64)
    key[has_key] = inverse[:int(has_key.sum())]
    bound[has_bound] = inverse[int(has_key.sum()):]
    return KeyIntervals(key, bound, bound, "&".join(p.key_name for p in parts),
                        "&".join(p.bound_name for p in parts))


def _one_number_per_row(codes: np.ndarray) -> np.ndarray:
    """Rows of non-negative codes as one integer each, equal exactly for equal rows (mixed
    radix; each column's codes are first made dense, so the product stays small)."""
    number = np.zeros(codes.shape[0], dtype=np.int64)
    for column in codes.T:
        distinct, dense = np.unique(column, return_inverse=True)
        number = number * distinct.size + dense.ravel()
        _, number = np.unique(number, return_inverse=True)  # dense again: never overflows
        number = number.ravel()
    return number


def _within_codes(codes: KeyIntervals, interval: KeyIntervals) -> KeyIntervals:
    """Equal codes and an interval of keys, as one interval of ``code * span + 1 + key``.

    Interval bounds lie in [-1, K] for K distinct keys, so ``span`` K + 2 keeps each
    code's block apart; a source without a code accepts nothing (bounds -2)."""
    span = int(max(interval.key.max(initial=-1), interval.high.max(initial=-1),
                   interval.low.max(initial=-1))) + 3
    valid_key = (codes.key >= 0) & (interval.key >= 0)
    key = np.where(valid_key, codes.key * span + 1 + interval.key, -1)
    valid_bound = codes.low >= 0
    base = codes.low * span + 1
    low = np.where(valid_bound, base + np.clip(interval.low, -1, span - 2), -2)
    high = np.where(valid_bound, base + np.clip(interval.high, -1, span - 2), -2)
    return KeyIntervals(key, low, high, f"{codes.key_name}|{interval.key_name}",
                        f"{codes.bound_name}|{interval.bound_name}")


def value_ranks(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct finite values, sorted, and each object's rank among them (-1: NaN)."""
    finite = np.isfinite(values)
    distinct = np.unique(values[finite])
    ranks = np.full(values.size, -1, dtype=np.int64)
    ranks[finite] = np.searchsorted(distinct, values[finite])
    return distinct, ranks


def per_object(ranks: np.ndarray, low: np.ndarray, high: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Each object's interval of ranks, from the intervals found per distinct value (rank
    -1, a missing value, accepts nothing: [K, -1])."""
    present = ranks >= 0
    object_low = np.full(ranks.size, low.size, dtype=np.int64)
    object_high = np.full(ranks.size, -1, dtype=np.int64)
    object_low[present], object_high[present] = low[ranks[present]], high[ranks[present]]
    return object_low, object_high


def first_true(distinct: np.ndarray, sources: np.ndarray,
               test: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
    """For each source, the first index into ``distinct`` where ``test`` holds (its size
    when nowhere), for a test false then true along the sorted values.

    ``test(candidate_values, source_positions)`` is evaluated elementwise, so the answer
    is the kind's own float comparison, not an approximation of it (a binary search,
    ~log2(K) vectorised rounds).
    """
    low = np.zeros(sources.size, dtype=np.int64)
    high = np.full(sources.size, distinct.size, dtype=np.int64)
    everyone = np.arange(sources.size)
    while True:
        open_ = low < high
        if not open_.any():
            return low
        who = everyone[open_]
        middle = (low[who] + high[who]) // 2
        holds = test(distinct[middle], who)
        high[who] = np.where(holds, middle, high[who])
        low[who] = np.where(holds, low[who], middle + 1)
