"""Learning thresholds and the geometry of spatial relations: configuration, kept apart
from what is learned.

Every setting's check is declared once, on its field (:func:`_setting`): the kind of value
it takes (a number, a switch, one of named rules) and its bounds. One checker
(:func:`_check_settings`) reads those declarations for :class:`LearningConfig` and
:class:`Geometry` alike, so a new setting gets its checks, and its JSON form (``null`` for
an infinite one), by its declaration alone; ``docs/conventions.md`` still describes each.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, Literal

from .errors import KfsemError

__all__ = ["Geometry", "LearningConfig"]

RangeRule = Literal["tolerance", "two_sigma", "min_max"]
LinearToleranceRule = Literal["tolerance", "sigmas"]


@dataclass(frozen=True)
class _Rule:
    """How one setting is checked (a field's ``metadata["rule"]``).

    A number of at least 0 and finite unless said otherwise; ``choices``: one of these
    names instead; ``switch``: true or false instead.
    """

    choices: tuple[str, ...] = ()
    switch: bool = False
    share: bool = False  # at most 1
    between: bool = False  # strictly between 0 and 1 (checked before the others)
    whole: bool = False  # a whole number (3.0 is taken for 3)
    least: tuple[float, str] | None = None  # a larger lower bound, and why (checked first)
    options: tuple[float, ...] = ()  # the only numbers allowed (checked first)
    unbounded: bool = False  # may be infinite (off), stored as JSON null


def _setting(default: Any, **rule: Any) -> Any:
    """A field whose checks are declared with it (the keywords of :class:`_Rule`)."""
    return dataclasses.field(default=default, metadata={"rule": _Rule(**rule)})


def _rules(record: type) -> dict[str, _Rule]:
    return {field.name: field.metadata["rule"] for field in dataclasses.fields(record)
            if "rule" in field.metadata}


def _first_checks(record: str, name: str, rule: _Rule, value: Any) -> None:
    """The checks a setting's own rule puts before the common ones."""
    if rule.choices and value not in rule.choices:
        raise KfsemError(f"{record}.{name} is {value!r}; "
                         f"use one of {', '.join(map(repr, rule.choices))}")
    if rule.options and value not in rule.options:
        raise KfsemError(f"{record}.{name} is {value!r}; use "
                         + " or ".join(f"{option:g}" for option in rule.options))
    if rule.least is not None and isinstance(value, (int, float)) and value < rule.least[0]:
        raise KfsemError(f"{record}.{name} must be at least {rule.least[0]:g}: {rule.least[1]}")
    if rule.between and isinstance(value, (int, float)) and not 0 < value < 1:
        raise KfsemError(f"{record}.{name} is {value!r}; it must lie between 0 and 1 "
                         "(e.g. 0.95)")


def _common_checks(record: str, name: str, rule: _Rule, value: Any,
                   unbounded: tuple[str, ...]) -> None:
    """Every switch is a bool, every number a real number of at least 0 within its rule."""
    if rule.switch:
        if not isinstance(value, bool):
            raise KfsemError(f"{record}.{name} is {value!r}; it must be true or false")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise KfsemError(f"{record}.{name} is {value!r}; it must be a number of at least 0")
    if value == math.inf and not rule.unbounded:
        off = f" (only {', '.join(unbounded)} may be off)" if unbounded else ""
        raise KfsemError(f"{record}.{name} is infinite; give a finite number{off}")
    if rule.whole and value != int(value):
        raise KfsemError(f"{record}.{name} is {value!r}; give a whole number")
    if rule.share and value > 1:
        raise KfsemError(f"{record}.{name} is {value!r}; it is a share between 0 and 1")


def _check_settings(settings: object, own_check: Callable[[], None] | None = None) -> None:
    """Check every declared setting of a record: the first checks of all, then
    ``own_check`` (the record's own), then the common checks of all, in field order."""
    record = type(settings).__name__
    rules = _rules(type(settings))
    for name, rule in rules.items():
        _first_checks(record, name, rule, getattr(settings, name))
    if own_check is not None:
        own_check()
    unbounded = tuple(sorted(name for name, rule in rules.items() if rule.unbounded))
    for name, rule in rules.items():
        if not rule.choices:
            _common_checks(record, name, rule, getattr(settings, name), unbounded)


@dataclass(frozen=True, kw_only=True)
class Geometry:
    """The geometry of the spatial relations ("on", "next to", "has"), as learning saw it
    and reproduction must judge it: a task model's ``config.geometry``.

    In a model file these three settings stay where they always were, among ``config``'s
    settings (``docs/model-schema.md``), so files of any version read alike.

    Parameters
    ----------
    next_to_distance
        Largest horizontal gap between two objects' bounding boxes for them to
        be "next to" each other.
    on_top_tolerance
        Largest vertical gap between an object's bottom and another's top for
        it to rest "on top of" the other.
    sensor_noise
        The standard deviation (m) of recorded positions. Spatial relations
        allow three times it: "on" lets the centre lie that far outside the
        support's footprint and the bottom that much farther from its top,
        "next to" lets the gap and the height overlap miss by as much. The
        paper's rules: 0.
    """

    next_to_distance: float = _setting(0.05)
    on_top_tolerance: float = _setting(0.01)
    sensor_noise: float = _setting(0.005)

    def __post_init__(self) -> None:
        _check_settings(self)


@dataclass(frozen=True, kw_only=True)
class LearningConfig:
    """Every threshold learning uses.

    The defaults suit real recordings (5 mm motion capture or vision, a few
    demonstrations); :meth:`paper` gives the paper's own rules, which reproduce
    its tables. Lengths are in metres; continuous-attribute thresholds are in
    the attribute's own unit (metres for ``size``).

    Parameters
    ----------
    w_max
        A continuous attribute of a group is constrained only when its standard
        deviation across demonstrations is below ``w_max`` (paper: 2 cm).
    correlation_threshold
        Two groups' continuous attribute is linearly related when the absolute
        Pearson correlation across demonstrations is at least this (paper: 0.65).
    range_rule
        ``"tolerance"`` (default): a normal tolerance interval that holds
        ``range_coverage`` of the values with confidence ``range_confidence``
        for the number of demonstrations n (wide for n = 3, narrowing as n
        grows). ``"two_sigma"`` (the paper's rule): mean +- ``range_sigmas``
        standard deviations. ``"min_max"``: the range of the observed values,
        as the paper's tables read for Figure 2.
    range_coverage, range_confidence
        The share of values a ``"tolerance"`` range holds, and how sure it is.
    range_normality_p_value
        A ``"tolerance"`` range of four values or more is taken as normal only
        when Shapiro-Wilk's p-value is at least this. A sample it rejects (most
        values one size and a few others: an object shown again and again, the
        top of a size ladder) gets the distribution-free factor instead:
        Chebyshev's 1 / sqrt(1 - ``range_coverage``) times the same upper
        confidence bound on sigma, so more demonstrations of one object do not
        shrink the range below the other objects seen. Three values are always
        taken as normal: the test can then only reject a near tie, and a
        distribution-free range from three admits almost anything. 0: always
        normal (the rule before this setting).
    range_sigmas
        Width of the ``two_sigma`` range in standard deviations (paper: 2).
    std_ddof
        Delta degrees of freedom of the standard deviation: 1 is the sample
        standard deviation, the one that reproduces the paper's tables.
    range_floor
        Smallest half-width of a learned range, so that an attribute seen with
        one value (sigma = 0) still admits measurement noise.
    linear_tolerance_rule
        How far a linear relation a = X*b + Y lets |a - (X*b + Y)| go.
        ``"tolerance"`` (default): the normal tolerance interval of the fit's
        residuals for n demonstrations and the fit's n - 2 degrees of freedom,
        holding ``range_coverage`` of them with confidence
        ``linear_tolerance_confidence`` (wide for 3 demonstrations, narrowing as
        n grows, like a range). ``"sigmas"`` (the paper's):
        ``linear_tolerance_sigmas`` times the RMS of the residuals, whatever n.
        Never below ``linear_tolerance_floor``.
    linear_tolerance_confidence
        How sure a ``"tolerance"`` line's tolerance is to hold ``range_coverage``
        of the residuals: 0.99, not a range's 0.9, because three demonstrations
        leave a line's spread one degree of freedom, so three points that
        happen to lie almost on a line would otherwise give one run in ten a
        tolerance tighter than the objects really vary (measured: serving's two
        fruits of one kind, 97.2 -> 99.8 % scene-exact at three demonstrations).
    linear_tolerance_sigmas, linear_tolerance_floor
        The width of a ``"sigmas"`` tolerance in RMS residuals, and the
        smallest tolerance of either rule.
    min_correlation_samples
        Fewest demonstrations for a correlation to mean anything (with two,
        any two varying attributes correlate perfectly).
    geometry
        The spatial relations' thresholds (:class:`Geometry`: ``next_to_distance``,
        ``on_top_tolerance``, ``sensor_noise``), used by learning and by reproduction.
    grasp_radius
        When ``held`` is derived from the gripper, the object whose centre is
        nearest the end effector, and within this distance, is the one grasped.
    continuous_change_tolerance
        A continuous attribute counts as changed between keyframes only when
        it moves by more than this (so perception noise is not an action).
    relevance_ratio
        A continuous attribute of a group is constrained only when its
        standard deviation across demonstrations is also below this share of
        the attribute's spread over every object of the demonstrations' first
        keyframes: sizes that vary as much as the scene's objects do are free,
        whatever their absolute spread. Infinity: the paper's absolute
        ``w_max`` alone.
    correlation_p_value
        A linear relation is learned only when its correlation is also
        significant: the two-sided p-value of Pearson's r for n
        demonstrations is at most this (1: no test, the paper's rule).
    order_margin
        Two groups' continuous attribute is ordered when, in every
        demonstration, one exceeds the other by more than this, unless the
        linear relations tying them (with their tolerances) already order them
        so over the demonstrated values; the learned ordering demands the same
        margin.
        Infinity: no orderings (the paper's rule).
    order_p_value
        Orderings are kept only where so consistent an order is unlikely by
        chance: were the values of the k groups a chain of orderings connects
        exchangeable, n demonstrations would all show one order of them with
        probability (k!)^(1 - n), which must be at most this (one pair in
        three demonstrations: 0.25, a chain of three: 1/36). 1: every
        consistent ordering is kept.
    situational_evidence
        A situational object is learned only when the related objects share
        a discrete attribute value in every demonstration (true), not merely
        because some object stood near the reference each time (false, the
        paper's rule). True also learns container mates: what else stands in
        the object a reference stands in (the box's other fruit), judged as
        objects next to the reference are.
    situational_chance
        With ``situational_evidence``: objects standing *next to* the reference
        whose shared value they would show by chance with at least this
        probability (as if drawn at random from each demonstration's other
        objects, as many as stood next to it) are clutter, unless they also
        share a value with another group's objects in every demonstration that
        is no coincidence (it varies between demonstrations, or is itself that
        unlikely for as many objects as stood next to it). "On" and "has" are
        never judged so: an object on another is put there. 1: no such test.
    agreement
        The share of demonstrations (and more than half) that must agree for the
        others to be settled by them, with a warning naming each: a release
        "away from every object" (measurement noise), or in another relation
        than theirs, takes, of the objects within reach, the one most like
        their references; a situational "on"/"has" object they show is taken
        within reach where noise broke the relation, and a "next to" one within
        that relation's own noise allowance, only when it holds a value the
        agreeing demonstrations' neighbours all hold and is not in an "on"/"has"
        relation to the reference that enough of them show. Below 1, a release next to
        several objects also takes the one most like the other demonstrations'
        references. 1: every demonstration must agree (the paper's rule).
    question_chance
        A learned constraint that chance alone would show with at least this probability
        is *doubtful*: the model records it with its chance (``doubtful``), for the
        teacher to confirm or drop (:func:`~kfsem_csp.questions`). It changes no
        constraint: few demonstrations cannot tell an intended value from an accidental
        one, so both are kept and asked about. 1: nothing is doubtful.
    implied_equalities
        An equality between two groups that their discrete domains already imply (both
        red in every demonstration) is learned too: redundant while the domains stand,
        it keeps what the demonstrations showed (the same colour) when the teacher drops
        the domains as chance (:mod:`~kfsem_csp.asking`). False: the paper's rule, which
        leaves it out.
    regrasp
        A put-down followed at once by a grasp of the same object, with
        nothing else changing, is a fumble, not part of the task: both
        keyframes are dropped (true). False: the paper's rule.
    attributes
        Per-attribute overrides of the settings that judge one attribute's
        values (``ATTRIBUTE_SETTINGS``), e.g. ``{"weight": {"w_max": 0.5,
        "range_rule": "min_max"}}`` for an attribute in kilograms; an
        attribute not named uses the settings above.
    """

    w_max: float = _setting(0.02)
    correlation_threshold: float = _setting(0.65, share=True)
    range_rule: RangeRule = _setting("tolerance", choices=("tolerance", "two_sigma", "min_max"))
    range_sigmas: float = _setting(2.0)
    std_ddof: int = _setting(1, options=(0, 1), whole=True)
    range_floor: float = _setting(0.005)
    linear_tolerance_rule: LinearToleranceRule = _setting("tolerance",
                                                          choices=("tolerance", "sigmas"))
    linear_tolerance_sigmas: float = _setting(2.0)
    linear_tolerance_floor: float = _setting(0.003)
    linear_tolerance_confidence: float = _setting(0.99, between=True)
    min_correlation_samples: int = _setting(3, whole=True, least=(
        3, "with two demonstrations every correlation is +-1"))
    geometry: Geometry = dataclasses.field(default_factory=Geometry)
    grasp_radius: float = _setting(0.08)
    continuous_change_tolerance: float = _setting(0.001)
    range_coverage: float = _setting(0.95, between=True)
    range_confidence: float = _setting(0.9, between=True)
    range_normality_p_value: float = _setting(0.05, share=True)
    relevance_ratio: float = _setting(0.5, unbounded=True)
    correlation_p_value: float = _setting(0.05, share=True)
    order_margin: float = _setting(0.002, unbounded=True)
    order_p_value: float = _setting(0.05, share=True)
    situational_evidence: bool = _setting(True, switch=True)
    situational_chance: float = _setting(0.05, share=True)
    agreement: float = _setting(0.6, share=True)
    question_chance: float = _setting(0.001, share=True)
    implied_equalities: bool = _setting(True, switch=True)
    regrasp: bool = _setting(True, switch=True)
    attributes: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)

    #: The settings an entry of ``attributes`` may override.
    ATTRIBUTE_SETTINGS: ClassVar[tuple[str, ...]] = (
        "w_max", "range_rule", "range_sigmas", "range_floor", "range_coverage",
        "range_confidence", "range_normality_p_value", "relevance_ratio",
        "correlation_threshold", "correlation_p_value",
        "linear_tolerance_rule", "linear_tolerance_sigmas", "linear_tolerance_floor",
        "linear_tolerance_confidence", "order_margin", "order_p_value")

    def for_attribute(self, name: str) -> LearningConfig:
        """The settings that judge attribute ``name``: these, with its overrides."""
        overrides: dict[str, Any] = dict(self.attributes.get(name) or {})
        if not overrides:
            return self
        return dataclasses.replace(self, **overrides, attributes={})

    @classmethod
    def paper(cls, **changes: Any) -> LearningConfig:
        """The paper's rules (Sen et al. 2024), which reproduce its tables."""
        rules: dict[str, Any] = {
            "range_rule": "two_sigma", "linear_tolerance_rule": "sigmas",
            "geometry": Geometry(sensor_noise=0.0), "correlation_p_value": 1.0,
            "relevance_ratio": math.inf,
            "order_margin": math.inf, "order_p_value": 1.0, "situational_evidence": False,
            "situational_chance": 1.0, "regrasp": False, "agreement": 1.0,
            "implied_equalities": False,
            "range_normality_p_value": 0.0}
        return cls(**{**rules, **changes})

    def __post_init__(self) -> None:
        if not isinstance(self.geometry, Geometry):
            raise KfsemError(f"LearningConfig.geometry is {self.geometry!r}; give a "
                             "kfsem_csp.config.Geometry")
        _check_settings(self, self._check_attributes)

    def _check_attributes(self) -> None:
        if not isinstance(self.attributes, Mapping):
            raise KfsemError(f"LearningConfig.attributes is {self.attributes!r}; give "
                             '{attribute: {setting: value}}, e.g. {"size": {"w_max": 0.03}}')
        frozen = {}
        for name, overrides in self.attributes.items():
            if not isinstance(name, str) or not isinstance(overrides, Mapping):
                raise KfsemError(f"LearningConfig.attributes[{name!r}] is {overrides!r}; give "
                                 "{setting: value} for an attribute named by a string")
            unknown = sorted(set(overrides) - set(self.ATTRIBUTE_SETTINGS))
            if unknown:
                raise KfsemError(f"LearningConfig.attributes[{name!r}] sets {unknown}, which "
                                 "is no per-attribute setting; those are "
                                 f"{list(self.ATTRIBUTE_SETTINGS)}")
            settings: dict[str, Any] = {
                key: math.inf if value is None and key in self.UNBOUNDED else value
                for key, value in overrides.items()}
            try:
                dataclasses.replace(self, **settings, attributes={})  # checks the values
            except KfsemError as error:
                raise KfsemError(f"in LearningConfig.attributes[{name!r}]: {error}") from None
            frozen[name] = MappingProxyType(dict(settings))
        object.__setattr__(self, "attributes", MappingProxyType(frozen))

    #: Settings that may be infinite (off), stored as JSON ``null``.
    UNBOUNDED: ClassVar[tuple[str, ...]]

    def to_dict(self) -> dict[str, Any]:
        """The configuration as a JSON-ready dictionary (infinity as ``None``).

        The geometry's settings are stored among the others, where model files have
        always kept them.
        """
        def stored(key: str, value: Any) -> Any:
            return None if key in self.UNBOUNDED and value == math.inf else value

        data: dict[str, Any] = {}
        for field in dataclasses.fields(self):
            if field.name == "geometry":
                data.update(dataclasses.asdict(self.geometry))
            elif field.name != "attributes":
                data[field.name] = stored(field.name, getattr(self, field.name))
        if self.attributes:  # left out when empty: files of models without overrides stay as they were
            data["attributes"] = {name: {key: stored(key, value)
                                         for key, value in overrides.items()}
                                  for name, overrides in self.attributes.items()}
        return data

    @classmethod
    def stored_names(cls) -> tuple[str, ...]:
        """The settings a stored configuration may hold, the geometry's among them."""
        return tuple(name for field in dataclasses.fields(cls)
                     for name in ([f.name for f in dataclasses.fields(Geometry)]
                                  if field.name == "geometry" else [field.name]))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LearningConfig:
        """Rebuild a configuration; unknown keys are an error, not ignored."""
        known = set(cls.stored_names())
        unknown = sorted(set(data) - known)
        if unknown:
            raise KfsemError(
                f"unknown learning setting(s) {unknown}; known ones are {sorted(known)}"
            )
        settings: dict[str, Any] = {key: math.inf if value is None and key in cls.UNBOUNDED
                                    else value for key, value in data.items()}
        geometry = {field.name: settings.pop(field.name)
                    for field in dataclasses.fields(Geometry) if field.name in settings}
        return cls(**settings, geometry=Geometry(**geometry))

    @classmethod
    def from_stored(cls, data: dict[str, Any]) -> LearningConfig:
        """The configuration a model was learned with, from its file.

        A setting the file lacks was learned before that setting existed, with
        the paper's rule, so it takes the :meth:`paper` value; except a line's
        confidence, which was the ranges' (``range_confidence``) until it had its own.
        """
        earlier = {"linear_tolerance_confidence": data["range_confidence"]} if (
            "range_confidence" in data and "linear_tolerance_confidence" not in data) else {}
        return cls.from_dict({**cls.paper().to_dict(), **earlier, **data})


LearningConfig.UNBOUNDED = tuple(sorted(
    name for name, rule in _rules(LearningConfig).items() if rule.unbounded))
