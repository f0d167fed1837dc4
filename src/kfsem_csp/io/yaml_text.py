"""YAML documents: the same content as the JSON files, read with ruamel.yaml in safe mode.

YAML 1.2 (ruamel.yaml's default), not PyYAML's 1.1: ``on`` and ``no`` stay strings and
``5e-2`` is a number. Safe mode builds only plain data. What JSON cannot hold is refused,
not converted: a date or time (``2024-01-01``), binary data, a set, a key that is not a
string; and a key repeated in one mapping. Syntax errors name the line and column.

The node graph is checked as it is composed, before any Python object is built, so that a
small file cannot stand for a huge or endless document: nesting deeper than
:data:`MAX_YAML_DEPTH` levels (aliases expanded), an alias inside the node it names (a
cycle), aliases that repeat more nodes than the file writes out plus
:data:`ALIAS_ALLOWANCE` (a "billion laughs" alias bomb), and an integer of more digits
than Python converts are refused with the line of the alias or node.

ruamel.yaml is an optional extra (``pip install "kfsem-csp[yaml]"``), imported only when
a YAML file is read.
"""

from __future__ import annotations

import functools
import sys
from typing import TYPE_CHECKING, Any

from ..errors import InputFormatError

if TYPE_CHECKING:
    from ruamel.yaml.composer import Composer

__all__ = ["ALIAS_ALLOWANCE", "MAX_YAML_DEPTH", "parse_yaml", "yaml_line", "YAML_SUFFIXES"]

#: File name endings read as YAML; every other file is read as JSON.
YAML_SUFFIXES = (".yaml", ".yml")
#: The deepest nesting of a YAML document, aliases expanded (the formats need at most 9).
MAX_YAML_DEPTH = 100
#: Nodes that aliases may repeat beyond as many as the file writes out itself.
ALIAS_ALLOWANCE = 100_000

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
    reader.Composer = _bounded_composer()
    try:
        data = reader.load(text)
    except _Refused as refused:
        raise InputFormatError(f"file '{source}' is refused at line {refused.line} of the "
                               f"YAML: {refused.problem}. {refused.fix}") from None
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


class _Refused(Exception):
    """A YAML document beyond the limits, found at ``line`` (from 1)."""

    def __init__(self, line: int, problem: str, fix: str) -> None:
        super().__init__(problem)
        self.line, self.problem, self.fix = line, problem, fix


@functools.cache
def _bounded_composer() -> type[Composer]:
    """ruamel.yaml's Composer, counting as it composes (see the module's docstring).

    Every node adds its expanded size and height to the collection it is in; an anchored
    node keeps them, so an alias costs what it names without being walked again.
    """
    from ruamel.yaml.composer import Composer
    from ruamel.yaml.events import AliasEvent
    from ruamel.yaml.nodes import ScalarNode

    class BoundedComposer(Composer):
        def __init__(self, loader: Any = None) -> None:
            super().__init__(loader)
            self.open: list[list[int]] = []  # per open collection: expanded nodes, height
            self.named: dict[int, tuple[int, int]] = {}  # id of an anchored node: the same
            self.written = self.repeated = 0

        def compose_node(self, parent: Any, index: Any) -> Any:
            event = self.parser.peek_event()
            line = event.start_mark.line + 1
            if isinstance(event, AliasEvent):
                target = self.anchors.get(event.anchor)
                if target is not None:  # else ruamel refuses the undefined alias
                    self.repeat(target, event.anchor, line)
                return super().compose_node(parent, index)
            if len(self.open) >= MAX_YAML_DEPTH:
                raise _too_deep(line)
            self.open.append([1, 0])
            node = super().compose_node(parent, index)
            nodes, height = self.open.pop()
            if isinstance(node, ScalarNode):
                _check_integer(node, line)
            if node.anchor is not None:
                self.named[id(node)] = (nodes, height + 1)
            self.written += 1
            self.count(nodes, height + 1)
            return node

        def repeat(self, target: Any, anchor: str, line: int) -> None:
            size = self.named.get(id(target))
            if size is None:
                raise _Refused(line, f"the alias *{anchor} is inside the node &{anchor} it "
                               "names, which would make the document endless",
                               "Write the data out instead of the alias")
            nodes, height = size
            if len(self.open) + height > MAX_YAML_DEPTH:
                raise _too_deep(line)
            self.repeated += nodes
            if self.repeated > self.written + ALIAS_ALLOWANCE:
                raise _Refused(line, f"up to the alias *{anchor}, aliases repeat "
                               f"{self.repeated:,} nodes but the file writes out only "
                               f"{self.written:,} (at most {ALIAS_ALLOWANCE:,} more are "
                               "allowed)", "Write the data out instead of nesting aliases "
                               "(this is how an alias bomb looks)")
            self.count(nodes, height)

        def count(self, nodes: int, height: int) -> None:
            if self.open:
                total = self.open[-1]
                total[0] += nodes
                total[1] = max(total[1], height)

    return BoundedComposer


def _too_deep(line: int) -> _Refused:
    return _Refused(line, f"it nests more than {MAX_YAML_DEPTH} levels deep (aliases "
                    "expanded)", "Demonstration, scene and sidecar files nest at most 9 "
                    "levels; check the file's structure")


def _check_integer(node: Any, line: int) -> None:
    """Refuse a decimal integer of more digits than Python converts (0 is no limit)."""
    limit = sys.get_int_max_str_digits()
    if not limit or str(node.tag) != "tag:yaml.org,2002:int":
        return
    digits = node.value.lstrip("+-").replace("_", "")
    if digits[:2].lower() not in ("0x", "0o", "0b") and len(digits) > limit:
        raise _Refused(line, f"an integer of {len(digits):,} digits is more than the "
                       f"{limit:,} Python reads", "Write plausible numbers (see the format's "
                       "limits)")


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
