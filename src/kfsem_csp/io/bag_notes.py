"""What a bag import noticed but did not refuse: inferred gripper levels, sidecar objects absent
from a bag. Said once, where the caller can see it.

Inside :func:`collected_notes` (``kfsem import-bag`` prints them to standard error) each
:class:`ImportNote` is collected in order; outside it, it goes to the ``kfsem_csp.io.bags``
logger at INFO level, so a Python caller sees it with ``logging.basicConfig(level="INFO")``.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass

__all__ = ["ImportNote", "note", "collected_notes"]

_LOGGER = logging.getLogger("kfsem_csp.io.bags")
_COLLECTED: ContextVar[list[ImportNote] | None] = ContextVar("kfsem_bag_notes", default=None)


@dataclass(frozen=True)
class ImportNote:
    """One thing noticed while reading bag ``bag``, in a sentence."""

    bag: str
    text: str

    def __str__(self) -> str:
        return f"bag '{self.bag}': {self.text}"


def note(bag: str, text: str) -> None:
    """Tell the caller ``text`` about bag ``bag``."""
    collected = _COLLECTED.get()
    if collected is None:
        _LOGGER.info("%s", ImportNote(bag, text))
    else:
        collected.append(ImportNote(bag, text))


@contextmanager
def collected_notes() -> Iterator[list[ImportNote]]:
    """The notes of the imports run inside it, in the order they were made."""
    collected: list[ImportNote] = []
    token = _COLLECTED.set(collected)
    try:
        yield collected
    finally:
        _COLLECTED.reset(token)
