"""JSON Schemas (draft 2020-12) of the files kfsem-csp reads and writes.

``demonstrations`` (``kfsem.demonstrations/1``), ``scene`` (``kfsem.scene/1``), ``model``
(``kfsem.model/1``) and ``solution`` (what ``Solution.to_dict()`` and ``kfsem solve --json``
write) ship as ``<name>.schema.json`` in this package, for any JSON Schema tool. They are as
strict as the loaders wherever JSON Schema can say it; the rules only the loaders check
(a quaternion's length, unique ids, references between fields, ...) are listed in each
schema's ``description`` and in ``docs/formats.md``, "JSON Schemas". kfsem-csp itself never
validates with them: its loaders are the reference, and ``kfsem validate FILE`` runs them.

>>> from kfsem_csp import schemas
>>> schemas.schema("scene")["title"]
'kfsem scene file (kfsem.scene/1)'
"""

from __future__ import annotations

import json
import sys
from importlib.resources import files
from typing import TYPE_CHECKING, Any

from ..errors import KfsemError

if TYPE_CHECKING:
    if sys.version_info >= (3, 11):
        from importlib.resources.abc import Traversable
    else:
        from importlib.abc import Traversable

__all__ = ["FORMATS", "NAMES", "path", "schema"]

#: The schemas shipped, by name.
NAMES = ("demonstrations", "scene", "model", "solution")
#: The schema name of each file ``format`` (a solution has no ``format`` field).
FORMATS = {
    "kfsem.demonstrations/1": "demonstrations",
    "kfsem.scene/1": "scene",
    "kfsem.model/1": "model",
}


def path(name: str) -> Traversable:
    """The shipped schema file of ``name`` (one of :data:`NAMES`, or a file format string).

    A :class:`~importlib.resources.abc.Traversable`: a :class:`pathlib.Path` for an
    ordinary install; use ``.read_text()`` or :func:`schema` to read it wherever it lies.
    """
    name = FORMATS.get(name, name)
    if name not in NAMES:
        raise KfsemError(f"there is no JSON Schema named {name!r}; the schemas are "
                         f"{', '.join(NAMES)} (or a format: {', '.join(FORMATS)})")
    return files(__name__).joinpath(f"{name}.schema.json")


def schema(name: str) -> dict[str, Any]:
    """The JSON Schema of ``name`` (see :func:`path`) as a new dictionary."""
    document: dict[str, Any] = json.loads(path(name).read_text(encoding="utf-8"))
    return document
