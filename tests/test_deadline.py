"""kfsem_csp.deadline: time-limit checking and the Deadline clock (a fake clock, no waiting)."""

import math
import threading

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


def test_within_without_a_limit_runs_the_step_in_the_callers_thread():
    assert Deadline().within(threading.current_thread) is threading.current_thread()


def test_within_runs_no_step_once_the_deadline_has_passed(clock):
    deadline = Deadline(1.0)
    clock.now += 1.0
    ran = []
    with pytest.raises(TimeLimitReached):
        deadline.within(lambda: ran.append(True))
    assert ran == []


def test_within_hands_back_the_steps_answer_and_what_it_raises():
    deadline = Deadline(60)
    assert deadline.within(lambda: 42) == 42

    def failing():
        raise ValueError("from the step's thread")

    with pytest.raises(ValueError, match="from the step's thread"):
        deadline.within(failing)


def test_within_leaves_a_step_that_outlasts_the_deadline_behind_and_asks_it_to_stop():
    release, stopped = threading.Event(), threading.Event()

    def stuck():
        if not release.wait(60):
            raise AssertionError("never released: within waited for the step")

    try:
        with pytest.raises(TimeLimitReached):
            Deadline(0.01).within(stuck, stop=stopped.set)
        assert stopped.is_set()
    finally:
        release.set()
