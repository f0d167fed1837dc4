"""Reading JSON text strictly, for every file kfsem-csp reads.

One parser for demonstrations, scenes and model files: a key written twice in one object
is refused (JSON readers differ on which one wins), and every way the text can fail to
be JSON (bad syntax, a byte-order mark, nesting too deep, an integer of more digits than
Python converts, bytes that are not UTF-8) is raised as one :class:`JsonTextProblem`
whose fields each file reader words in its own error.
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass
from typing import Any

__all__ = ["JsonTextProblem", "parse_json", "decode_utf8", "line_column"]


@dataclass
class JsonTextProblem(Exception):
    """Why a text is not a JSON document we read.

    ``kind`` is ``"syntax"`` (``detail`` the parser's message), ``"bom"``,
    ``"repeated_key"`` (``key``, and ``keys`` of that object), ``"depth"``, ``"digits"``
    (``detail`` Python's message) or ``"encoding"`` (``byte``, the offending value, at ``offset``);
    ``line`` and ``column`` count from 1 and are 0 when unknown.
    """

    kind: str
    detail: str = ""
    line: int = 0
    column: int = 0
    key: str = ""
    keys: tuple[str, ...] = ()
    byte: int = 0
    offset: int = 0  # of the byte, from 0


def line_column(before: str) -> tuple[int, int]:
    """Line and column (from 1) just after ``before``, the text that precedes a place."""
    return before.count("\n") + 1, len(before) - (before.rfind("\n") + 1) + 1


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict:
    result = dict(pairs)
    if len(result) != len(pairs):
        seen: set[str] = set()
        repeated = next(k for k, _ in pairs if k in seen or seen.add(k))  # type: ignore[func-returns-value]
        raise JsonTextProblem("repeated_key", key=repeated, keys=tuple(result))
    return result


def decode_utf8(raw: bytes) -> str:
    """The text of a file's bytes; :class:`JsonTextProblem` ``"encoding"`` if not UTF-8."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        line, column = line_column(raw[:error.start].decode("utf-8"))  # valid up to there
        raise JsonTextProblem("encoding", line=line, column=column, byte=raw[error.start],
                              offset=error.start) from None


def parse_json(text: str) -> Any:
    """The JSON document of ``text``; :class:`JsonTextProblem` for anything else."""
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as error:
        kind = "bom" if error.msg.startswith("Unexpected UTF-8 BOM") else "syntax"
        raise JsonTextProblem(kind, error.msg, error.lineno, error.colno) from None
    except RecursionError:
        raise JsonTextProblem("depth") from None
    except ValueError as error:  # an integer literal beyond Python's digit limit
        run = re.search(f"[0-9]{{{sys.get_int_max_str_digits() + 1},}}", text)
        line, column = (0, 0) if run is None else line_column(text[:run.start()])
        raise JsonTextProblem("digits", str(error), line, column) from None
