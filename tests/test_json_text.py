"""The one strict JSON reader every input file and model file goes through."""

import sys

import pytest

from kfsem_csp.io.json_text import JsonTextProblem, decode_utf8, line_column, parse_json


def problem(text: str) -> JsonTextProblem:
    with pytest.raises(JsonTextProblem) as raised:
        parse_json(text)
    return raised.value


def test_a_document_is_read_with_its_types():
    assert parse_json('{"a": [1, 2.5, "x", true, null]}') == {"a": [1, 2.5, "x", True, None]}


def test_a_key_written_twice_is_refused_with_the_key_and_the_object_keys():
    found = problem('{"a": 1, "b": 2, "a": 3}')
    assert (found.reason, found.key, found.keys) == ("repeated_key", "a", ("a", "b"))


def test_a_key_written_twice_deep_inside_is_refused_too():
    assert problem('[{"x": {"k": 1, "k": 1}}]').reason == "repeated_key"


def test_bad_syntax_has_its_line_and_column():
    found = problem('{\n  "a": 1,\n  "b" 2}')
    assert (found.reason, found.line, found.column) == ("syntax", 3, 7)


def test_a_byte_order_mark_is_named():
    assert problem('\ufeff{"a": 1}').reason == "bom"


def test_nesting_too_deep_to_read_is_named():
    assert problem("[" * 100_000 + "]" * 100_000).reason == "depth"


def test_nesting_too_deep_has_its_depth_and_where_it_is_first_reached():
    # brackets inside strings (one escaped quote among them) are not nesting
    text = '{"a": "[[\\"{",\n "b": [' + "[" * 5000 + "]" * 5000 + '], "c": [[[]]]}'
    found = problem(text)
    assert (found.reason, found.detail, found.line, found.column) == ("depth", "5,002 levels", 2,
                                                                   5007)


def test_an_integer_beyond_pythons_digit_limit_has_its_place():
    digits = "9" * (sys.get_int_max_str_digits() + 1)
    found = problem(f'{{"a":\n {digits}}}')
    assert (found.reason, found.line, found.column) == ("digits", 2, 2)


def test_bytes_that_are_not_utf8_are_placed():
    assert decode_utf8("é\n".encode()) == "é\n"
    with pytest.raises(JsonTextProblem) as raised:
        decode_utf8(b'{"a":\n "\xff"}')
    found = raised.value
    assert (found.reason, found.byte, found.offset, found.line, found.column) == (
        "encoding", 0xFF, 8, 2, 3)


@pytest.mark.parametrize("before, expected", [("", (1, 1)), ("ab", (1, 3)), ("a\nbc", (2, 3))])
def test_line_column_counts_from_one(before, expected):
    assert line_column(before) == expected
