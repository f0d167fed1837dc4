"""Learning thresholds: configuration, kept apart from what is learned."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

from .errors import KfsemError

__all__ = ["LearningConfig"]

RangeRule = Literal["two_sigma", "min_max"]


@dataclass(frozen=True, kw_only=True)
class LearningConfig:
    """Every threshold learning uses, with the paper's defaults.

    Lengths are in metres; continuous-attribute thresholds are in the
    attribute's own unit (metres for ``size``).

    Parameters
    ----------
    w_max
        A continuous attribute of a group is constrained only when its standard
        deviation across demonstrations is below ``w_max`` (paper: 2 cm).
    correlation_threshold
        Two groups' continuous attribute is linearly related when the absolute
        Pearson correlation across demonstrations is at least this (paper: 0.65).
    range_rule
        ``"two_sigma"`` (the paper's rule): the admitted range is
        mean +- ``range_sigmas`` standard deviations. ``"min_max"``: the range
        of the observed values, as the paper's tables read for Figure 2.
    range_sigmas
        Width of the ``two_sigma`` range in standard deviations (paper: 2).
    std_ddof
        Delta degrees of freedom of the standard deviation: 1 is the sample
        standard deviation, the one that reproduces the paper's tables.
    range_floor
        Smallest half-width of a learned range, so that an attribute seen with
        one value (sigma = 0) still admits measurement noise.
    linear_tolerance_sigmas, linear_tolerance_floor
        A linear relation a = X*b + Y admits |a - (X*b + Y)| up to
        max(floor, sigmas * RMS of the fit's residuals).
    min_correlation_samples
        Fewest demonstrations for a correlation to mean anything (with two,
        any two varying attributes correlate perfectly).
    next_to_distance
        Largest horizontal gap between two objects' bounding boxes for them to
        be "next to" each other.
    on_top_tolerance
        Largest vertical gap between an object's bottom and another's top for
        it to rest "on top of" the other.
    grasp_radius
        When ``held`` is derived from the gripper, the object whose centre is
        nearest the end effector, and within this distance, is the one grasped.
    continuous_change_tolerance
        A continuous attribute counts as changed between keyframes only when
        it moves by more than this (so perception noise is not an action).
    """

    w_max: float = 0.02
    correlation_threshold: float = 0.65
    range_rule: RangeRule = "two_sigma"
    range_sigmas: float = 2.0
    std_ddof: int = 1
    range_floor: float = 0.005
    linear_tolerance_sigmas: float = 2.0
    linear_tolerance_floor: float = 0.003
    min_correlation_samples: int = 3
    next_to_distance: float = 0.05
    on_top_tolerance: float = 0.01
    grasp_radius: float = 0.08
    continuous_change_tolerance: float = 0.001

    def __post_init__(self) -> None:
        if self.range_rule not in ("two_sigma", "min_max"):
            raise KfsemError(
                f"LearningConfig.range_rule is {self.range_rule!r}; "
                "use 'two_sigma' or 'min_max'"
            )
        if self.std_ddof not in (0, 1):
            raise KfsemError(f"LearningConfig.std_ddof is {self.std_ddof!r}; use 0 or 1")
        if self.min_correlation_samples < 3:
            raise KfsemError(
                "LearningConfig.min_correlation_samples must be at least 3: "
                "with two demonstrations every correlation is +-1"
            )
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name == "range_rule":
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
                raise KfsemError(
                    f"LearningConfig.{field.name} is {value!r}; it must be a "
                    "number of at least 0"
                )

    def to_dict(self) -> dict[str, Any]:
        """The configuration as a JSON-ready dictionary."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LearningConfig:
        """Rebuild a configuration; unknown keys are an error, not ignored."""
        known = {field.name for field in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise KfsemError(
                f"unknown learning setting(s) {unknown}; known ones are {sorted(known)}"
            )
        return cls(**data)
