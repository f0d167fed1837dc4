"""The checks of ``kind_checks.assert_kind_battery`` over every registered constraint kind:
a kind registered without an example here fails, so none escapes the battery."""

from pathlib import Path

import pytest
from kind_checks import assert_kind_battery

from kfsem_csp import load_model, load_scene, model_from_dict
from kfsem_csp.model.constraints import OrderRelation, domain_kinds, edge_kinds

ROOT = Path(__file__).resolve().parent.parent

#: tag -> (bundled task, the id of one of its constraints of that kind)
EXAMPLES = {
    "discrete": ("figure2", None),
    "continuous": ("figure2", None),
    "equal": ("figure2", None),
    "linear": ("figure2", None),
    "relation": ("figure2", None),
    "distinct_object": ("stacking", None),
    "same_object": ("sorting", None),
    "order": ("stacking", "order:c2-c3:size"),
}
SCENES = {"figure2": "scene.json", "stacking": "case2.json", "sorting": "scene1.json"}


def example(tag: str):
    task, key = EXAMPLES[tag]
    model = load_model(ROOT / "models" / f"{task}.json")
    if key is not None:  # no bundled model has one: the stacking model's c2 and c3, ordered
        document = model.to_dict()
        ordered = OrderRelation(groups=("c2", "c3"), attribute="size", larger=True,
                                margin=0.002)
        document["edges"].append({"source": "c2", "target": "c3", "key": ordered.id,
                                  **ordered.to_json()})
        model = model_from_dict(document)
    constraint = next(c for c in model.constraints()
                      if type(c).tag == tag and key in (None, c.id))
    return model, constraint, load_scene(ROOT / "instances" / task / "scenes" / SCENES[task])


def test_every_registered_kind_has_an_example():
    assert set(EXAMPLES) == {*domain_kinds(), *edge_kinds()}


@pytest.mark.parametrize("tag", sorted({*domain_kinds(), *edge_kinds()}))
def test_the_battery_holds_for_every_registered_kind(tag):
    assert_kind_battery(*example(tag))
