"""Reading input text strictly, for every file kfsem-csp reads.

One bounded reader for every input file and standard input (:func:`read_input_text`: at
most :func:`max_input_bytes` bytes, so ``/dev/zero`` is refused, not read until memory
runs out) and one parser for demonstrations, scenes and model files: a key written twice
in one object is refused (JSON readers differ on which one wins), and every way the text
can fail to be JSON (bad syntax, a byte-order mark, nesting too deep, an integer of more
digits than Python converts, bytes that are not UTF-8, too many bytes) is raised as one
:class:`JsonTextProblem` whose fields each file reader words in its own error.
"""

from __future__ import annotations

import json
import os
import re
import stat
import sys
from dataclasses import dataclass
from typing import IO, Any

from ..errors import KfsemError

__all__ = ["INPUT_LIMIT_VARIABLE", "MAX_INPUT_BYTES", "JsonTextProblem", "decode_utf8",
           "line_column", "max_input_bytes", "parse_json", "read_input", "read_input_text"]

#: The largest input read by default, in bytes: 128 MiB, over three times a 100,000-object
#: scene written as indented JSON (40 MB; 22 MB without indentation).
MAX_INPUT_BYTES = 128 * 2**20
#: The environment variable that sets another limit (a whole number of bytes).
INPUT_LIMIT_VARIABLE = "KFSEM_MAX_INPUT_BYTES"
_CHUNK = 2**24


@dataclass
class JsonTextProblem(Exception):
    """Why a text is not a JSON document we read.

    ``reason`` is ``"syntax"`` (``detail`` the parser's message), ``"bom"``,
    ``"repeated_key"`` (``key``, and ``keys`` of that object), ``"depth"`` (``detail`` how
    deep; the place is where that depth is first reached), ``"digits"`` (``detail`` Python's
    message), ``"encoding"`` (``byte``, the offending value, at ``offset``) or ``"size"``
    (``detail`` the limit passed, said for a message); ``line`` and ``column`` count from 1
    and are 0 when unknown.
    """

    reason: str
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
        reason = "bom" if error.msg.startswith("Unexpected UTF-8 BOM") else "syntax"
        raise JsonTextProblem(reason, error.msg, error.lineno, error.colno) from None
    except RecursionError:
        depth, line, column = _deepest(text)
        raise JsonTextProblem("depth", f"{depth:,} levels", line, column) from None
    except ValueError as error:  # an integer literal beyond Python's digit limit
        run = re.search(f"[0-9]{{{sys.get_int_max_str_digits() + 1},}}", text)
        line, column = (0, 0) if run is None else line_column(text[:run.start()])
        raise JsonTextProblem("digits", str(error), line, column) from None


#: A string (its closing quote optional, so that no text makes the search backtrack) or a
#: bracket.
_BRACKETS = re.compile(r'"(?:[^"\\]|\\.)*"?|[\[\]{}]')


def _deepest(text: str) -> tuple[int, int, int]:
    """The deepest nesting of arrays and objects in ``text`` (strings skipped), and the line
    and column where it is first reached."""
    depth = deepest = at = 0
    for match in _BRACKETS.finditer(text):
        bracket = match.group()
        if bracket in "[{":
            depth += 1
            if depth > deepest:
                deepest, at = depth, match.start()
        elif bracket in "]}":
            depth -= 1
    return (deepest, *line_column(text[:at]))


def max_input_bytes() -> int:
    """The most bytes read from one input: :data:`MAX_INPUT_BYTES`, or the environment
    variable :data:`INPUT_LIMIT_VARIABLE` when it is set."""
    setting = os.environ.get(INPUT_LIMIT_VARIABLE)
    if setting is None:
        return MAX_INPUT_BYTES
    try:
        limit = int(setting.strip().replace("_", ""))
    except ValueError:
        limit = 0
    if limit < 1:
        raise KfsemError(f"the environment variable {INPUT_LIMIT_VARIABLE} is {setting!r}; set "
                         "it to a positive whole number of bytes (or unset it for the default "
                         f"{MAX_INPUT_BYTES:,})")
    return limit


def _too_large(limit: int) -> JsonTextProblem:
    return JsonTextProblem("size", f"larger than {limit:,} bytes, the most kfsem-csp reads from "
                                   f"one input (set the environment variable "
                                   f"{INPUT_LIMIT_VARIABLE} to read larger ones)")


def read_input(source: str | os.PathLike | IO[Any]) -> bytes:
    """The bytes of a file (a path) or of an open stream (standard input), read to its end.

    At most one byte past the limit is read, in chunks, whatever the input is (a FIFO, a
    device, a pipe); a regular file larger than the limit is refused before reading it.

    Raises
    ------
    JsonTextProblem
        ``"size"`` when the input holds more than :func:`max_input_bytes` bytes.
    OSError, ValueError
        When a path cannot be opened (ValueError: e.g. a NUL in it).
    """
    limit = max_input_bytes()
    if not isinstance(source, (str, os.PathLike)):
        return _bounded(source, limit)
    with open(source, "rb") as stream:
        status = os.fstat(stream.fileno())
        if stat.S_ISREG(status.st_mode) and status.st_size > limit:
            raise _too_large(limit)
        return _bounded(stream, limit)


def _bounded(stream: IO[Any], limit: int) -> bytes:
    chunks: list[bytes] = []
    total = 0
    while total <= limit:
        chunk = stream.read(min(_CHUNK, limit + 1 - total))
        if not chunk:
            break
        if isinstance(chunk, str):  # a text stream (standard input replaced by text)
            chunk = chunk.encode("utf-8", "surrogatepass")
        chunks.append(chunk)
        total += len(chunk)
    if total > limit:
        raise _too_large(limit)
    return b"".join(chunks)


def read_input_text(source: str | os.PathLike | IO[Any]) -> str:
    """The UTF-8 text of :func:`read_input`; :class:`JsonTextProblem` ``"encoding"`` if it
    is not UTF-8."""
    return decode_utf8(read_input(source))
