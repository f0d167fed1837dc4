"""The error tree: every error raised for bad input is a :class:`KfsemError`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = [
    "Place",
    "KfsemError",
    "InputFormatError",
    "InconsistentDemonstrationsError",
    "ModelFileError",
    "SceneError",
    "ProblemTooLargeError",
    "RulesError",
    "ObjectiveError",
]


@dataclass(frozen=True)
class Place:
    """Where in the input a problem is, carried by every :class:`KfsemError` as ``place``.

    One type for every reader: an input file (``file``, ``demonstration``, ``keyframe``,
    ``object_id``), a record built in code (``header`` names it, ``field`` its field) and a
    model document (``header``, then the path of ``parts``: group, constraint, field).
    Keyframes are numbered from 1 as a person counts them in the file. :meth:`fail` words
    a problem at this place; the message forms are those every reader has always used.

    Parameters
    ----------
    header
        How the thing read is named in a message (``"model file 'm.json'"``,
        ``"Scene"``); without it, the file.
    advice
        The fix a message ends with when :meth:`fail` is given none.
    error
        The :class:`KfsemError` subclass :meth:`fail` makes.
    """

    header: str | None = None
    advice: str = ""
    file: object = None
    demonstration: str | None = None
    keyframe: int | None = None
    object_id: str | None = None
    field: str | None = None
    parts: tuple[str, ...] = ()
    error: type[KfsemError] | None = None

    def at(self, *parts: str, **where: Any) -> Place:
        """This place, deeper: ``parts`` added to the document path, ``where`` replaced."""
        # Not dataclasses.replace: readers call this for every object of a file, and a
        # frozen record's __init__ is seven times slower than copying its dictionary.
        unknown = where.keys() - self.__dict__.keys()
        if unknown:
            raise TypeError(f"a Place has no {sorted(unknown)}")
        place = object.__new__(Place)
        place.__dict__.update(self.__dict__, **where)
        if parts:
            place.__dict__["parts"] = self.parts + parts
        return place

    def describe(self) -> str:
        """E.g. ``file 'd.json', demonstration 'demo 1', keyframe 2, object 'A'``."""
        named = [
            self.header,
            None if self.file is None else f"file '{self.file}'",
            None if self.demonstration is None else f"demonstration '{self.demonstration}'",
            None if self.keyframe is None else f"keyframe {self.keyframe}",
            None if self.object_id is None else f"object '{self.object_id}'",
            None if self.field is None else f"field '{self.field}'"]
        return ", ".join(part for part in named if part is not None) or "the input"

    def fail(self, problem: str, fix: str | None = None) -> KfsemError:
        """The error of ``problem`` here, ending with ``fix`` (else the place's advice)."""
        path = ", ".join(self.parts)
        ending = fix if fix is not None else self.advice
        message = f"{self.describe()}: {path + ': ' if path else ''}{problem}."
        return (self.error or KfsemError)(message + (f" {ending}" if ending else ""),
                                          place=self)


class KfsemError(ValueError):
    """Base class of every error kfsem-csp raises for bad input or bad use.

    ``place`` is where in the input the problem is (a :class:`Place`; empty when the
    error names no place).
    """

    place: Place = Place()

    def __init__(self, *args: object, place: Place | None = None) -> None:
        super().__init__(*args)
        if place is not None:
            self.place = place


class InputFormatError(KfsemError):
    """A demonstrations or scene file does not follow ``docs/formats.md``."""


class InconsistentDemonstrationsError(KfsemError):
    """The demonstrations load, but cannot be learned from together."""


class ModelFileError(KfsemError):
    """A task-model file is unreadable, of an unknown version, or inconsistent."""


class SceneError(KfsemError):
    """A scene does not fit the task model it is reproduced with."""


class ProblemTooLargeError(KfsemError):
    """A scene would need more memory than kfsem-csp allows itself; refused before trying."""


class RulesError(KfsemError):
    """An operator rule (a pin, an exclusion, a relaxation, a workspace) does not fit the
    task model or the scene, or a model with rules is used where only a learned one can be."""


class ObjectiveError(KfsemError):
    """An objective that cannot be used: a bad number or point, an unknown object."""
