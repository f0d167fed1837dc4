"""YAML documents: the same content as the JSON files, read with ruamel.yaml in safe mode.

YAML 1.2 (ruamel.yaml's default), not PyYAML's 1.1: ``on`` and ``no`` stay strings and
``5e-2`` is a number. Safe mode builds only plain data. What JSON cannot hold is refused,
not converted: a date or time (``2024-01-01``), binary data, a set, a key that is not a
string; and a key repeated in one mapping. Syntax errors name the line and column.

ruamel.yaml is an optional extra (``pip install "kfsem-csp[yaml]"``), imported only when
a YAML file is read.
"""

from __future__ import annotations

from typing import Any

from ..errors import InputFormatError

__all__ = ["parse_yaml", "yaml_line", "YAML_SUFFIXES"]

#: File name endings read as YAML; every other file is read as JSON.
YAML_SUFFIXES = (".yaml", ".yml")

_PLAIN = (str, int, float, bool, type(None))


def parse_yaml(text: str, source: str) -> Any:
    """The plain data (dicts, lists, strings, numbers, booleans, None) of a YAML text.

    Raises
    ------
    InputFormatError
        For a syntax error (with its line and column), a repeated key, a value JSON
        cannot hold, or when ruamel.yaml is not installed.
    """
    try:
        from ruamel.yaml import YAML
        from ruamel.yaml.error import MarkedYAMLError, YAMLError
    except ImportError:
        raise InputFormatError(f"file '{source}' is YAML, and reading YAML needs ruamel.yaml: "
                               "pip install \"kfsem-csp[yaml]\" (or write the file as JSON)"
                               ) from None
    reader = YAML(typ="safe", pure=True)
    try:
        data = reader.load(text)
    except MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = error.problem or error.context or "unreadable"
        raise InputFormatError(f"file '{source}' is not valid YAML{at}: {what}. Fix the YAML "
                               "there (a repeated key: keep one of them)") from None
    except YAMLError as error:
        raise InputFormatError(f"file '{source}' is not valid YAML: {error}. Fix the YAML"
                               ) from None
    return _plain(data, source, "the document")


def _plain(value: Any, source: str, where: str) -> Any:
    if isinstance(value, dict):
        for key in value:
            if not isinstance(key, str):
                raise InputFormatError(f"file '{source}': {where} has the key {key!r}, which "
                                       "is not a string. Quote it")
        return {key: _plain(item, source, f"'{key}'") for key, item in value.items()}
    if isinstance(value, list):
        return [_plain(item, source, f"an item of {where}") for item in value]
    if isinstance(value, _PLAIN):
        return value
    raise InputFormatError(f"file '{source}': {where} holds {value!r} ({type(value).__name__}), "
                           "which a JSON file could not hold. Quote it if it is text (dates "
                           "and times are read as such)")


def yaml_line(text: str, demonstration: str | None, keyframe: int | None,
              object_id: str | None) -> int | None:
    """The line (from 1) where a YAML document's demonstration, keyframe (from 1) or object
    starts, the innermost one named; None when it cannot be told."""
    try:
        from ruamel.yaml import YAML
        document = YAML(typ="rt", pure=True).load(text)
    except Exception:  # the safe reading already succeeded: this only adds a line number
        return None
    if not isinstance(document, dict):
        return None
    if "demonstrations" in document:
        for number, entry in enumerate(document.get("demonstrations") or [], start=1):
            name = str(entry.get("name", f"#{number}")) if isinstance(entry, dict) else None
            if name == demonstration:
                return _within(document["demonstrations"], number - 1, entry, keyframe,
                               object_id)
        return None
    return _object_line(document.get("objects"), object_id)


def _line(container: Any, index: Any) -> int | None:
    try:
        return int(container.lc.item(index)[0]) + 1
    except (AttributeError, KeyError, IndexError, TypeError):
        return None


def _within(demonstrations: Any, index: int, entry: Any, keyframe: int | None,
            object_id: str | None) -> int | None:
    here = _line(demonstrations, index)
    frames = entry.get("keyframes")
    if keyframe is None or not isinstance(frames, list) or not 0 < keyframe <= len(frames):
        return here
    frame = frames[keyframe - 1]
    inner = _object_line(frame.get("objects") if isinstance(frame, dict) else None, object_id)
    return inner or _line(frames, keyframe - 1) or here


def _object_line(objects: Any, object_id: str | None) -> int | None:
    if object_id is None or not isinstance(objects, list):
        return None
    for k, obj in enumerate(objects):
        if isinstance(obj, dict) and str(obj.get("id")) == object_id:
            return _line(objects, k)
    return None
