"""kfsem_csp.deadline: time-limit checking and the Deadline clock (a fake clock, no waiting)."""

import math

import pytest

import kfsem_csp
from kfsem_csp import KfsemError
from kfsem_csp import deadline as deadline_module
from kfsem_csp.deadline import Deadline, TimeLimitReached, check_time_limit


class FakeClock:
    def __init__(self, now=100.0):
        self.now = now

    def __call__(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    fake = FakeClock()
    monkeypatch.setattr(deadline_module.time, "monotonic", fake)
    return fake


@pytest.mark.parametrize("given, expected", [(None, None), (1, 1.0), (0.25, 0.25), (1e-9, 1e-9)])
def test_a_time_limit_is_none_or_positive_seconds(given, expected):
    seconds = check_time_limit(given)
    assert seconds == expected and (seconds is None or type(seconds) is float)


@pytest.mark.parametrize("given", [0, 0.0, -1, math.nan, True, False, "1", [1]])
def test_anything_else_is_a_kfsem_error_naming_the_value(given):
    with pytest.raises(KfsemError, match=r"time_limit is .*; give a positive number of seconds "
                                         r"or None"):
        check_time_limit(given)
    with pytest.raises(KfsemError):
        Deadline(given)


def test_without_a_limit_nothing_ever_runs_out(clock):
    deadline = Deadline()
    clock.now += 1e9
    assert not deadline.limited and deadline.remaining() is None and not deadline.expired()
    deadline.check()


def test_the_remaining_time_counts_down_to_zero_and_then_check_raises(clock):
    deadline = Deadline(2.0)
    assert deadline.limited and deadline.remaining() == 2.0
    clock.now += 0.5
    assert deadline.remaining() == 1.5 and not deadline.expired()
    deadline.check()
    clock.now += 1.5  # exactly at the end: expired
    assert deadline.remaining() == 0.0 and deadline.expired()
    with pytest.raises(TimeLimitReached):
        deadline.check()
    clock.now += 10
    assert deadline.remaining() == 0.0  # never negative


def test_the_clock_starts_when_the_deadline_is_made(clock):
    clock.now = 500.0
    deadline = Deadline(1.0)
    clock.now = 500.75
    assert deadline.remaining() == pytest.approx(0.25)


def test_running_out_is_internal_not_a_kfsem_error():
    """The public functions catch it and answer with status unknown instead."""
    assert not issubclass(TimeLimitReached, KfsemError)
    assert "TimeLimitReached" not in kfsem_csp.__all__
