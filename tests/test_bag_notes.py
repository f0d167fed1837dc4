"""Import notes: collected inside collected_notes, logged outside it."""

from __future__ import annotations

import logging

import pytest

from kfsem_csp.io.bag_notes import ImportNote, collected_notes, note


def test_notes_are_collected_in_order_inside_and_only_inside(
        caplog: pytest.LogCaptureFixture) -> None:
    with collected_notes() as notes:
        note("a.mcap", "first")
        with collected_notes() as inner:
            note("b.mcap", "inner")
        note("a.mcap", "second")
    assert notes == [ImportNote("a.mcap", "first"), ImportNote("a.mcap", "second")]
    assert [str(n) for n in inner] == ["bag 'b.mcap': inner"]
    with caplog.at_level(logging.INFO, logger="kfsem_csp.io.bags"):
        note("c.mcap", "logged")
    assert caplog.messages == ["bag 'c.mcap': logged"]
