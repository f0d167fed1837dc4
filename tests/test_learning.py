"""Learning end to end: what the wiring of the stages guarantees."""

import json
from pathlib import Path

import pytest
from builders import cube, cylinder, demonstrations, keyframe

from kfsem_csp import InconsistentDemonstrationsError, learn, load_demonstrations
from kfsem_csp.io.inputs import demonstrations_from_dict
from kfsem_csp.precision import SIGNIFICANT_DIGITS

ROOT = Path(__file__).resolve().parent.parent


def _floats(value):
    if isinstance(value, float):
        yield value
    elif isinstance(value, dict):
        for item in value.values():
            yield from _floats(item)
    elif isinstance(value, list):
        for item in value:
            yield from _floats(item)


@pytest.mark.parametrize("task", ["sorting", "serving"])
def test_every_learned_float_is_stored_to_twelve_significant_digits(task):
    model = learn(load_demonstrations(ROOT / "instances" / task / "demonstrations.json"))
    for value in _floats(model.to_dict()):
        assert float(f"{value:.{SIGNIFICANT_DIGITS - 1}e}") == value


def test_learned_bounds_are_the_values_a_person_reads():
    """Mean - 2 sigma of 0.05, 0.06, 0.07 is 0.04, not 0.039999999999999994."""
    model = learn(load_demonstrations(ROOT / "instances" / "sorting" / "demonstrations.json"))
    assert model.to_dict()["nodes"][1]["unary"]["size"]["low"] == 0.04


def test_demonstrations_that_change_nothing_are_refused():
    still = [cube("O1", "red"), cylinder("O2", "red")]
    document = demonstrations([keyframe((0.4, 0.0, 0.3), "open", still)],
                              [keyframe((0.4, 0.0, 0.3), "open", still),
                               keyframe((0.5, 0.0, 0.3), "open", still)])
    with pytest.raises(InconsistentDemonstrationsError, match="no demonstration changes anything"):
        learn(demonstrations_from_dict(json.loads(json.dumps(document))))
