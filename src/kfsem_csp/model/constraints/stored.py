"""The optional stored form of a kind: its JSON fields, declared once in one table.

A kind that model files hold subclasses :class:`StoredDomain` (an entry under a group's
``unary``) or :class:`StoredEdge` (an edge) and lists its fields in ``json_fields``, in the
order they are checked; :meth:`~StoredDomain.check_json`, :meth:`~StoredDomain.from_json`
and :meth:`~StoredDomain.to_json` are derived from that table. A kind without a stored form
(the operator's rules of :mod:`kfsem_csp.reproduce.rules`) subclasses
:class:`~.base.ObjectConstraint` or :class:`~.base.PairConstraint` alone and is never
registered.

An edge is checked in this order: its keys (exactly ``source``, ``target``, ``key``,
``kind``, its fields and ``evidence``), the fields its id is made of (``keyed``), its groups
and key (:func:`~kfsem_csp.io.document_checks.check_between_objects`), its other fields, the
kind's :meth:`~StoredEdge.check_more`, and its evidence. It is written as ``kind``, its
fields, ``evidence``. A domain entry is checked as its keys (``kind`` and its fields), then
its fields; it is written as ``kind``, the fields marked ``first`` (the demonstrations'
values), then the others.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from ...io.document_checks import (
    Place,
    attribute_field,
    check_between_objects,
    check_keys,
    evidence_field,
    is_discrete_value,
    list_field,
    number_field,
    numbers_field,
    wrong,
)
from .base import ObjectConstraint, PairConstraint, thawed

if TYPE_CHECKING:
    from ...io.document_checks import ModelIndex

__all__ = ["JsonField", "StoredDomain", "StoredEdge", "real", "reals", "discrete", "discretes",
           "flag", "declared_attribute"]

#: Raises :class:`~kfsem_csp.ModelFileError` at the place for a wrong field of an entry.
Check = Callable[[Mapping[str, Any], Place, "ModelIndex"], object]


def _as_is(value: Any) -> Any:
    return value


@dataclass(frozen=True)
class JsonField:
    """One field of a kind's JSON form, named as the kind's dataclass field is."""

    name: str
    check: Check
    #: Part of the constraint's id: checked before an edge's key.
    keyed: bool = False
    #: The field's value of its JSON value (checked already).
    read: Callable[[Any], Any] = _as_is
    #: A domain's field written right after ``kind`` (the demonstrations' values).
    first: bool = False


def real(name: str, *, low: float | None = None, high: float | None = None) -> JsonField:
    """A finite number, within ``[low, high]`` when given."""
    return JsonField(name, lambda entry, place, index: number_field(entry, name, place,
                                                                     low=low, high=high))


def reals(name: str, *, first: bool = False) -> JsonField:
    """A non-empty array of finite numbers."""
    def check(entry: Mapping[str, Any], place: Place, index: ModelIndex) -> None:
        numbers_field(entry, name, place, len(list_field(entry, name, place, nonempty=True)))

    return JsonField(name, check, read=tuple, first=first)


def discrete(name: str) -> JsonField:
    """A discrete value: a string or a whole number."""
    def check(entry: Mapping[str, Any], place: Place, index: ModelIndex) -> None:
        if not is_discrete_value(entry[name]):
            raise wrong(place, name, entry[name], "a string or a whole number")

    return JsonField(name, check)


def discretes(name: str, *, first: bool = False) -> JsonField:
    """A non-empty array of discrete values."""
    def check(entry: Mapping[str, Any], place: Place, index: ModelIndex) -> None:
        for i, value in enumerate(list_field(entry, name, place, nonempty=True)):
            if not is_discrete_value(value):
                raise wrong(place, f"{name}[{i}]", value, "a string or a whole number")

    return JsonField(name, check, read=tuple, first=first)


def flag(name: str) -> JsonField:
    """true or false."""
    def check(entry: Mapping[str, Any], place: Place, index: ModelIndex) -> None:
        if not isinstance(entry[name], bool):
            raise wrong(place, name, entry[name], "true or false")

    return JsonField(name, check)


def declared_attribute(kind: str) -> JsonField:
    """``attribute``: an attribute the graph declares of ``kind``; part of the id."""
    return JsonField("attribute",
                     lambda entry, place, index: attribute_field(entry, place, index, kind),
                     keyed=True)


def _read(fields: tuple[JsonField, ...], entry: Mapping[str, Any]) -> dict[str, Any]:
    return {f.name: f.read(entry[f.name]) for f in fields}


class StoredDomain(ObjectConstraint):
    """A domain with a stored form: an entry under its group's ``unary``, keyed by attribute."""

    #: Its fields, in the order they are checked.
    json_fields: ClassVar[tuple[JsonField, ...]] = ()

    @classmethod
    def check_json(cls, entry: Mapping[str, Any], place: Place, index: ModelIndex) -> None:
        """Raise :class:`~kfsem_csp.ModelFileError` at ``place`` for anything wrong."""
        check_keys(entry, place, ("kind", *(f.name for f in cls.json_fields)))
        for f in cls.json_fields:
            f.check(entry, place, index)

    @classmethod
    def from_json(cls, groups: tuple[str, ...], entry: Mapping[str, Any]) -> StoredDomain:
        """The domain of a checked entry (which carries its ``attribute`` here)."""
        return cls(groups=groups, attribute=entry["attribute"], **_read(cls.json_fields, entry))

    def to_json(self) -> dict[str, Any]:
        """The entry under its group's ``unary``."""
        ordered = sorted(self.json_fields, key=lambda f: not f.first)
        return {"kind": self.tag, **{f.name: thawed(getattr(self, f.name)) for f in ordered}}


class StoredEdge(PairConstraint):
    """A pair constraint with a stored form: an edge from its source to its target."""

    #: Its fields, in the order they are checked (``evidence`` is every edge's, not listed).
    json_fields: ClassVar[tuple[JsonField, ...]] = ()

    @classmethod
    def json_key(cls, source: str, target: str, entry: Mapping[str, Any]) -> str:
        """The id of the edge ``entry`` (its keyed fields checked already)."""
        raise NotImplementedError

    @classmethod
    def check_more(cls, entry: Mapping[str, Any], place: Place, index: ModelIndex) -> None:
        """Checks across fields or edges, after the fields and before the evidence."""

    @classmethod
    def check_json(cls, entry: Mapping[str, Any], place: Place, index: ModelIndex) -> None:
        """Raise :class:`~kfsem_csp.ModelFileError` at ``place`` for anything wrong."""
        check_keys(entry, place, ("source", "target", "key", "kind",
                                  *(f.name for f in cls.json_fields), "evidence"))
        keyed = [f for f in cls.json_fields if f.keyed]
        for f in keyed:
            f.check(entry, place, index)
        check_between_objects(entry, place, index,
                              cls.json_key(entry["source"], entry["target"], entry))
        for f in cls.json_fields:
            if not f.keyed:
                f.check(entry, place, index)
        cls.check_more(entry, place, index)
        evidence_field(entry, place)

    @classmethod
    def from_json(cls, groups: tuple[str, ...], entry: Mapping[str, Any]) -> StoredEdge:
        """The constraint of a checked edge."""
        return cls(groups=groups, evidence=entry.get("evidence", {}), **_read(cls.json_fields, entry))

    def to_json(self) -> dict[str, Any]:
        """The edge's fields."""
        return {"kind": self.tag, **{f.name: thawed(getattr(self, f.name))
                                     for f in self.json_fields},
                "evidence": thawed(self.evidence)}
