"""kfsem_csp.learn.learner: learning end to end, what the wiring of the stages guarantees."""

import json
from pathlib import Path

import pytest
from builders import cube, cylinder, demonstrations, keyframe, stacking_document

from kfsem_csp import (
    InconsistentDemonstrationsError,
    KfsemError,
    LearningConfig,
    demonstrations_from_dict,
    learn,
    load_demonstrations,
)

ROOT = Path(__file__).resolve().parent.parent
SIGNIFICANT_DIGITS = 12  # docs/conventions.md, "Stored precision" (tests/test_precision.py)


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
    model = learn(load_demonstrations(ROOT / "instances" / "sorting" / "demonstrations.json"),
                  config=LearningConfig.paper())
    assert model.to_dict()["nodes"][1]["unary"]["size"]["low"] == 0.04


def test_demonstrations_that_change_nothing_are_refused():
    still = [cube("O1", "red"), cylinder("O2", "red")]
    document = demonstrations([keyframe((0.4, 0.0, 0.3), "open", still)],
                              [keyframe((0.4, 0.0, 0.3), "open", still),
                               keyframe((0.5, 0.0, 0.3), "open", still)])
    with pytest.raises(InconsistentDemonstrationsError, match="no demonstration changes anything"):
        learn(demonstrations_from_dict(json.loads(json.dumps(document))))


def test_demonstrations_that_cannot_be_grouped_are_refused_naming_their_file(tmp_path):
    """Found by tests/test_fuzz_cli.py: a 'held' flag lost from one keyframe drops the grasp,
    and the message named the demonstrations but not the file they are in."""
    document = json.loads((ROOT / "instances" / "stacking" / "demonstrations.json").read_text())
    del document["demonstrations"][1]["keyframes"][2]["objects"][0]["held"]
    path = tmp_path / "demos.json"
    path.write_text(json.dumps(document))
    with pytest.raises(InconsistentDemonstrationsError,
                       match=f"^file '{path}': The demonstrations keep different numbers") as refused:
        learn(load_demonstrations(path))
    assert refused.value.place.file == str(path)  # what the service's error answer reports


def test_learn_takes_a_demonstration_set_and_says_how_to_get_one():
    with pytest.raises(KfsemError, match=r"learn\(\) takes a DemonstrationSet, got dict; read a "
                                         r"file with kfsem_csp.load_demonstrations"):
        learn(stacking_document())


def test_the_model_keeps_its_config_and_what_each_demonstration_gave(stacking):
    assert stacking.config == LearningConfig()
    assert stacking.demonstration_names == ["demo 1", "demo 2", "demo 3"]
    assert [(d["keyframes"], d["kept"]) for d in stacking.graph.graph["demonstrations"]] == [
        (3, 3), (4, 3), (5, 3)]  # demonstration k hovers k - 1 times: never kept
    settings = LearningConfig(range_rule="min_max")
    assert learn(demonstrations_from_dict(stacking_document()), config=settings).config == settings
