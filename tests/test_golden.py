"""Behaviour is kept: every answer on the bundled instances and on seeded random tasks.

``tests/golden/outputs.json`` holds what kfsem-csp answered before the redesign into one
class per constraint kind (``tests/golden/snapshot.py`` says what is in it and how to
regenerate it when a change of behaviour is intended). Floats are compared within a
relative 1e-9; a number printed in text within one unit of its last printed digit, so
that another CPU's last-bit differences cannot fail the suite.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest
from model_compare import differences

HERE = Path(__file__).resolve().parent / "golden"
sys.path.insert(0, str(HERE))

from snapshot import OUTPUTS, snapshot  # noqa: E402

_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _last_digit(text: str) -> float:
    """One unit in the last printed digit of a number as text (``0.0350`` -> 1e-4)."""
    mantissa, _, exponent = text.lstrip("-").partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def text_differences(a: str, b: str, path: str) -> list[str]:
    """Texts equal but for numbers, each within one unit of its last printed digit."""
    if _NUMBER.split(a) != _NUMBER.split(b):
        return [f"{path}: texts differ:\n{a[:2000]}\n--- vs ---\n{b[:2000]}"]
    found = []
    for x, y in zip(_NUMBER.findall(a), _NUMBER.findall(b)):
        if "." not in x + y:  # names (c3, O12) and counts are exact
            if x != y:
                found.append(f"{path}: {x} is now {y}")
        elif abs(float(x) - float(y)) > 1.0001 * max(_last_digit(x), _last_digit(y)):
            found.append(f"{path}: the number {x} is now {y}")
    return found


def tree_differences(a, b, path: str = "outputs") -> list[str]:
    """:func:`differences`, with texts compared by :func:`text_differences`."""
    if isinstance(a, str) and isinstance(b, str):
        return [] if a == b else text_differences(a, b, path)
    if isinstance(a, dict) and isinstance(b, dict):
        found = [f"{path}.{key}: only in one" for key in sorted(set(a) ^ set(b))]
        for key in a:
            if key in b:
                found += tree_differences(a[key], b[key], f"{path}.{key}")
        return found
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for k, (x, y) in enumerate(zip(a, b))
                for d in tree_differences(x, y, f"{path}[{k}]")]
    return differences(a, b, path)


@pytest.fixture(scope="module")
def stored() -> dict:
    return json.loads(OUTPUTS.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def now() -> dict:
    return json.loads(json.dumps(snapshot()))  # as JSON would store it: lists, not tuples


@pytest.mark.parametrize("part", ["bundled", "random", "demo"])
def test_answers_are_what_they_were(stored, now, part):
    found = tree_differences(stored[part], now[part], part)
    assert not found, "\n".join(found[:20])


def test_text_comparison_sees_a_changed_word_and_a_changed_number():
    assert text_differences("c2 must be on c3 (0.0350)", "c2 must be on c4 (0.0350)", "t")
    assert text_differences("size 0.0350", "size 0.0352", "t")
    assert not text_differences("size 0.0350", "size 0.0351", "t")
    assert not text_differences("size 0.035", "size 0.035", "t")
