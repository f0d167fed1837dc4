"""The constraint-kind protocol: what every kind of learned constraint knows about itself.

A kind is a frozen dataclass, a subclass of :class:`ObjectConstraint` (a domain: which
objects one group may select, judged one object at a time) or of :class:`PairConstraint`
(which object pairs two groups may select). In its one file a kind says

* which groups it binds (``groups``) and its id (``id``, unique in a model);
* its words: its sentence (:meth:`~Constraint.sentence`), the parts of a structured reason
  (:meth:`ObjectConstraint.condition`, :meth:`~Constraint.shown_attributes`,
  :meth:`PairConstraint.partner_form`) and the learning report's advice
  (:meth:`~Constraint.suggestion`);
* its identity trait (:attr:`~Constraint.identity`, :meth:`~Constraint.equal_values_of`,
  :meth:`~Constraint.ordered_values_of`, :meth:`ObjectConstraint.value_range`), which the
  search, the repetition planner and the learner ask instead of its class;
* its evaluation on a typed scene as a mask over objects or object pairs, with the shared
  bound tolerance of :mod:`kfsem_csp.precision`;
* its independent check of one assignment (:meth:`~Constraint.holds`), in plain Python on
  the scene's raw values, which the checker uses to judge the masks;
* how the CP-SAT encoder and domain pruning treat it (:meth:`PairConstraint.encode`,
  :meth:`PairConstraint.narrow`), through small interfaces that keep ortools out of here.

Its stored form, a versioned JSON form, is optional: a kind that model files hold declares
its fields in one table (:mod:`.stored`), which checks, reads and writes them; the
operator's rules have none.

The compiler, the checker, the candidate matrix, explanations, plotting, the CLI and the
model file iterate over kinds (:mod:`.registry`) and never switch on a kind's name.
"""

from __future__ import annotations

import functools
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, ClassVar, Literal, Protocol

import numpy as np

from ...pair_sets import PairSet, SparsePairs

if TYPE_CHECKING:
    from ...config import LearningConfig
    from ...records import Scene
    from ...reproduce.scene_typing import SceneColumns

__all__ = [
    "Constraint",
    "ObjectConstraint",
    "PairConstraint",
    "PairEncoder",
    "PairMasks",
    "Shown",
    "frozen",
    "thawed",
    "number_text",
    "same_value",
    "real_number",
]


def number_text(value: float) -> str:
    """A number for people: four significant digits."""
    return f"{round(value, 9) + 0.0:.4g}"  # no 1e-17 residue, no "-0"


_LEAVES = (str, int, float, bool, type(None))


def frozen(value: Any) -> Any:
    """A read-only deep copy of a JSON-like tree: mapping proxies and tuples."""
    if isinstance(value, Mapping):
        return MappingProxyType({key: frozen(item) for key, item in value.items()})
    if isinstance(value, (list, tuple)):
        if all(type(item) in _LEAVES for item in value):  # a list of numbers: no recursion
            return tuple(value)
        return tuple(frozen(item) for item in value)
    return value


def thawed(value: Any) -> Any:
    """The JSON form of a :func:`frozen` tree: dicts and lists."""
    if isinstance(value, Mapping):
        return {key: thawed(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        if all(type(item) in _LEAVES for item in value):  # a list of numbers: no recursion
            return list(value)
        return [thawed(item) for item in value]
    return value


def same_value(a: Any, b: Any) -> bool:
    """Discrete equality: both present, of the same Python type, and equal."""
    return a is not None and b is not None and type(a) is type(b) and a == b


def real_number(value: Any) -> float | None:
    """The value as a float when it is a real number (bools and strings are not)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        return None
    return float(value)


def raw_value(scene: Scene, attribute: str, obj: int) -> Any:
    """An object's value of an attribute as the scene holds it (None: missing)."""
    values = scene.attributes.get(attribute)
    return None if values is None else values[obj]


@dataclass(frozen=True, kw_only=True)
class Constraint:
    """One learned constraint over one or two groups.

    Subclasses set the class attributes below and implement the methods; a kind
    is made known to models and files by :func:`~.registry.register`.
    """

    groups: tuple[str, ...]
    evidence: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)

    #: The kind's family as ids and reports name it: ``"unary"``, ``"equal"``, ...
    kind: ClassVar[str]
    #: The ``kind`` field of its JSON form (a domain entry's or an edge's).
    tag: ClassVar[str]
    #: Explanations prefer cores of more informative constraints (higher first).
    informative: ClassVar[int] = 0
    #: Whether :func:`~kfsem_csp.corrections` may relax it. False for the identities
    #: (relaxing "different objects" would let a robot place a cube on itself) and for
    #: operator rules (:mod:`kfsem_csp.reproduce.rules`: the operator's, not learned).
    relaxable: ClassVar[bool] = True
    #: Its identity trait (a pair kind's), which the propagation search and the repetition
    #: planner ask: "same" (both groups select one object), "distinct" (two different
    #: objects) or None (neither).
    identity: ClassVar[Literal["same", "distinct"] | None] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "groups", tuple(self.groups))
        object.__setattr__(self, "evidence", frozen(self.evidence))

    @property
    def id(self) -> str:
        """The constraint's id, unique in its model (it names kind, groups and subject)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ words
    def sentence(self) -> str:
        """What the constraint demands of a scene, in one sentence without a full stop."""
        raise NotImplementedError

    def label(self) -> str:
        """A few words for a picture of the model."""
        return self.sentence()

    def shown_attributes(self) -> tuple[str, ...]:
        """Attributes worth showing beside the objects an explanation lists."""
        return ()

    def suggestion(self, demonstrations: int) -> str | None:
        """The learning report's advice: which demonstration would tell whether it matters,
        after ``demonstrations`` that all showed it (None: no advice)."""
        return None

    def chance(self, shown: Shown) -> float | None:
        """How likely chance alone would have shown it in the demonstrations (``shown``:
        what they showed, :mod:`kfsem_csp.learn.chance`); None when it is no coincidence
        (an identity, an object put on another)."""
        return None

    # ------------------------------------------------------------------ identity
    def equal_values_of(self) -> str | None:
        """The discrete attribute whose value source and target must share (a link of an
        equality chain), or None."""
        return None

    def ordered_values_of(self) -> str | None:
        """The continuous attribute whose values it ties between its groups (an ordering or
        a line), or None."""
        return None

    # ------------------------------------------------------------------ judging
    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        """Whether scene objects (one per group, in ``groups`` order) satisfy it."""
        raise NotImplementedError


@dataclass(frozen=True, kw_only=True)
class ObjectConstraint(Constraint):
    """A domain: which objects one group may select, judged one object at a time."""

    attribute: str
    #: The declared kind of attribute it constrains: ``"discrete"`` or ``"continuous"``.
    attribute_kind: ClassVar[str]
    #: For a domain that reads no attribute (``attribute`` ""): whether an object a repair
    #: adds to the scene meets it (an exclusion does; a pin does not).
    admits_added_object: ClassVar[bool] = False
    kind: ClassVar[str] = "unary"
    informative: ClassVar[int] = 5

    @property
    def group(self) -> str:
        return self.groups[0]

    @functools.cached_property  # asked for at every step of a search
    def id(self) -> str:
        return f"unary:{self.group}:{self.attribute}"

    def condition(self) -> str:
        """What an object must have: ``shape 'cube'``, ``size between 0.035 and 0.045``."""
        raise NotImplementedError

    def domain_text(self) -> str:
        """The domain as a group's line shows it: ``shape = cube``."""
        raise NotImplementedError

    def sentence(self) -> str:
        return f"{self.group} must have {self.condition()}"

    def label(self) -> str:
        return self.domain_text()

    def object_mask(self, columns: SceneColumns) -> np.ndarray:
        """(N,) boolean over the scene's objects: which satisfy it."""
        raise NotImplementedError

    def value_range(self) -> tuple[float, float] | None:
        """The (low, high) bounds it puts on a continuous attribute; None when it puts none."""
        return None


class Shown(Protocol):
    """What the demonstrations showed, as :meth:`Constraint.chance` asks it."""

    def shares_holding(self, attribute: str, values: Sequence[Any]) -> list[float]:
        """Per demonstration, the share of its objects holding ``values[i]``."""
        ...  # pragma: no cover

    def shares_within(self, attribute: str, low: float, high: float) -> list[float]:
        """Per demonstration, the share of its objects whose value lies in [low, high]."""
        ...  # pragma: no cover

    def observed(self, group: str, attribute: str) -> tuple[Any, ...]:
        """A group's values, one per demonstration."""
        ...  # pragma: no cover

    def line_chance(self, constraint: Constraint, independent: Sequence[float],
                    dependent: Sequence[float]) -> float:
        """Pearson's p-value over the distinct points (1 with fewer than three)."""
        ...  # pragma: no cover

    def order_chance(self, constraint: Constraint) -> float:
        """(k!)^(1 - n) for the k groups the orderings on its attribute connect."""
        ...  # pragma: no cover


class PairMasks(Protocol):
    """What :meth:`PairConstraint.narrow` may ask: the constraint's pair set over
    candidate objects (:meth:`PairConstraint.pair_set`, computed once per scene)."""

    def pair_set(self, constraint: PairConstraint, rows: np.ndarray,
                 cols: np.ndarray) -> PairSet:
        ...  # pragma: no cover


class PairEncoder(Protocol):
    """The CP-SAT encoding a pair constraint chooses (:mod:`kfsem_csp.reproduce.encoding`)."""

    def allow_pairs(self, constraint: PairConstraint, literal: Any) -> None:
        ...  # pragma: no cover

    def same_object(self, constraint: PairConstraint, literal: Any) -> None:
        ...  # pragma: no cover

    def different_objects(self, constraint: PairConstraint, literal: Any) -> None:
        ...  # pragma: no cover


@dataclass(frozen=True, kw_only=True)
class PairConstraint(Constraint):
    """Which object pairs two groups may select; ``groups`` is (source, target)."""

    @property
    def has_pair_set(self) -> bool:
        """Whether :meth:`pair_set` says which pairs it allows: not for the identity kinds,
        which compare object indices and have nothing to look up."""
        return self.identity is None

    @property
    def source(self) -> str:
        return self.groups[0]

    @property
    def target(self) -> str:
        return self.groups[1]

    def pair_set(self, columns: SceneColumns, rows: np.ndarray, cols: np.ndarray,
                 config: LearningConfig) -> PairSet:
        """The pairs it allows with the source among ``rows`` and the target among
        ``cols`` (sorted object indices), in O(N + allowed pairs) memory
        (:mod:`kfsem_csp.pair_sets`). Key intervals must hold for every object of the
        scene, whatever ``rows`` and ``cols`` are (they are reused for any candidates);
        listed pairs need only cover ``rows`` x ``cols``.

        A kind may define :meth:`pair_mask` instead: its dense mask over the candidates
        is then listed here (simple to write; fine while candidates are few). Kinds with
        ``has_pair_set`` false (the identities) narrow and encode themselves.
        """
        if type(self).pair_mask is PairConstraint.pair_mask:
            raise NotImplementedError(f"{type(self).__name__} defines neither pair_set nor "
                                      "pair_mask")
        i, j = np.nonzero(self.pair_mask(columns, rows, cols, config))
        return SparsePairs.of(rows[i], cols[j])

    def pair_mask(self, columns: SceneColumns, rows: np.ndarray, cols: np.ndarray,
                  config: LearningConfig) -> np.ndarray:
        """(len(rows), len(cols)) boolean: source on object ``rows[k]``, target on ``cols[l]``."""
        return self.pair_set(columns, rows, cols, config).dense(rows, cols)

    def narrow(self, rows: np.ndarray, cols: np.ndarray,
               masks: PairMasks) -> tuple[np.ndarray, np.ndarray]:
        """The candidates of source and target that keep a partner under this constraint."""
        return masks.pair_set(self, rows, cols).narrow(rows, cols)

    def rejects(self, obj: int, as_source: bool, partners: np.ndarray, masks: PairMasks) -> bool:
        """Whether it leaves object ``obj`` (the source's when ``as_source``, else the
        target's) no partner among ``partners``, the other group's candidates."""
        one = np.array([obj])
        if as_source:
            return masks.pair_set(self, one, partners).count(one, partners) == 0
        return masks.pair_set(self, partners, one).count(partners, one) == 0

    def encode(self, encoder: PairEncoder, literal: Any) -> None:
        """Add ``literal => constraint`` to the CP-SAT model being built."""
        encoder.allow_pairs(self, literal)

    def placement(self, added_is_source: bool) -> str | None:
        """How an object added to a scene (a repair) is put to meet this constraint with
        the other group's object: "on" (on top of it), "next_to" (beside it), or None
        when an added object cannot meet it (the default, so a kind must opt in)."""
        return None

    def partner_form(self) -> str | None:
        """How an explanation lists what stands in this relation to an object: a format
        string for (object, partners), or None when it lists no partners."""
        return None

    @classmethod
    def count_line(cls, count: int) -> str:
        """One line for ``count`` of these, where a summary or a picture counts a kind
        instead of listing each."""
        return f"{count} constraints of kind {cls.kind}"
