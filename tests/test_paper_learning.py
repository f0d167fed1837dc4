"""Learning the paper's four examples gives the constraints the paper reports."""

from pathlib import Path

import pytest

from kfsem_csp import LearningConfig, learn, load_demonstrations

INSTANCES = Path(__file__).resolve().parent.parent / "instances"


def model_of(task, **config):
    return learn(load_demonstrations(INSTANCES / task / "demonstrations.json"),
                 config=LearningConfig.paper(**config))


def unary(model, group):
    result = {}
    for domain in model.group(group).domains:
        if domain.attribute_kind == "discrete":
            result[domain.attribute] = domain.value
        else:
            result[domain.attribute] = pytest.approx((domain.low, domain.high), abs=1e-9)
    return result


def edges(model, kind):
    return {key for _, _, key, data in model.graph.edges(keys=True, data=True)
            if data["kind"] == kind}


def linear(model, key):
    data = next(d for _, _, k, d in model.graph.edges(keys=True, data=True) if k == key)
    return pytest.approx((data["slope"], data["intercept"]), abs=1e-9)


def recorded_and_kept(model):
    return [(d["keyframes"], d["kept"]) for d in model.graph.graph["demonstrations"]]


def test_stacking_section_5_1():
    model = model_of("stacking")
    assert recorded_and_kept(model) == [(6, 3), (4, 3), (3, 3)]
    assert model.groups == ["c1", "c2", "c3"]
    assert unary(model, "c2") == {"category": "toy", "instance": "geometric", "shape": "cube",
                                  "size": (0.035, 0.045)}
    assert unary(model, "c3") == {"category": "toy", "instance": "geometric",
                                  "shape": "cylinder", "size": (0.025, 0.035)}
    assert edges(model, "equal") == {"equal:c2-c3:color"}
    assert edges(model, "linear") == set()  # sizes never vary: no correlation
    assert edges(model, "relation") == set()
    assert model.group("c2").effect == {"grasp": "grasping"}
    assert model.group("c3").effect == {"grasp": "on the table"}


def test_sorting_section_5_2():
    model = model_of("sorting")
    assert recorded_and_kept(model) == [(7, 7), (11, 7), (9, 7)]
    assert model.groups == [f"c{i}" for i in range(1, 8)]
    toy = {"category": "toy", "instance": "geometric"}
    assert unary(model, "c2") == {**toy, "size": (0.04, 0.08)}
    assert unary(model, "c4") == {**toy, "size": (0.03, 0.07)}
    assert unary(model, "c6") == {**toy, "size": (0.02, 0.06)}
    area = {"category": "furniture", "instance": "table", "color": "red", "shape": "rectangle",
            "size": (0.295, 0.305)}
    for group in ("c3", "c5", "c7"):
        assert unary(model, group) == area
    assert edges(model, "equal") == {"equal:c2-c4:shape", "equal:c4-c6:shape"}
    chains = {tuple(d["chain"]) for *_, d in model.graph.edges(keys=True, data=True)
              if d["kind"] == "equal"}
    assert chains == {("c2", "c4", "c6")}
    assert edges(model, "linear") == {"linear:c2-c4:size", "linear:c4-c6:size"}
    assert linear(model, "linear:c2-c4:size") == (1.0, -0.01)
    assert linear(model, "linear:c4-c6:size") == (1.0, -0.01)
    assert edges(model, "same_object") == {"same:c3-c5", "same:c3-c7", "same:c5-c7"}
    assert "distinct:c2-c4" in edges(model, "distinct_object")
    assert edges(model, "relation") == set()


def test_serving_section_5_3():
    model = model_of("serving")
    assert recorded_and_kept(model) == [(4, 3), (3, 3), (3, 3)]
    assert model.groups == ["c1", "c2", "c3", "c4", "c5", "c6"]
    assert unary(model, "c2") == {"category": "fruit", "size": (0.03, 0.09)}
    assert unary(model, "c3") == {"category": "kitchen tool", "instance": "plate",
                                  "color": "green", "shape": "rectangle",
                                  "size": (0.255, 0.265)}
    assert unary(model, "c4") == {"category": "furniture", "instance": "box",
                                  "color": "light brown", "shape": "rectangle",
                                  "size": (0.205, 0.215)}
    fruit = {"category": "fruit", "shape": "sphere", "size": (0.04, 0.07)}
    assert unary(model, "c5") == fruit and unary(model, "c6") == fruit
    situational = {g: (model.group(g).anchor, model.group(g).relation)
                   for g in ("c4", "c5", "c6")}
    assert situational == {"c4": ("c2", "on"), "c5": ("c2", "next_to"), "c6": ("c3", "has")}
    assert edges(model, "relation") == {"relation:c2-on-c4", "relation:c2-next_to-c5",
                                        "relation:c3-has-c6"}
    assert edges(model, "equal") == {"equal:c5-c6:color", "equal:c5-c6:instance"}
    assert edges(model, "linear") == {"linear:c5-c6:size"}
    assert linear(model, "linear:c5-c6:size") == (1.0, 0.0)


def test_figure_2_running_example():
    model = model_of("figure2")
    assert recorded_and_kept(model) == [(4, 3), (3, 3), (3, 3)]
    assert model.groups == ["c1", "c2", "c3", "c4"]
    assert (model.group("c4").anchor, model.group("c4").relation) == ("c2", "next_to")
    assert model.group("c4").domain("shape").value == "triangle"
    assert edges(model, "relation") == {"relation:c2-next_to-c4"}
    assert edges(model, "equal") == {"equal:c3-c4:color"}
    assert edges(model, "linear") == {"linear:c2-c3:size"}
    assert linear(model, "linear:c2-c3:size") == (1.0, 0.02)
    # The circle next to the larger rectangle in one demonstration only is an "other" object.
    assert all(model.group(g).role != "situational" or model.group(g).anchor != "c3"
               for g in model.groups)


def test_figure_2_size_table_reads_as_min_max_ranges():
    """The paper's 0.02-0.04 m and 0.04-0.06 m are the observed ranges (docs/method.md)."""
    assert unary(model_of("figure2", range_rule="min_max"), "c2")["size"] == (0.02, 0.04)
    assert unary(model_of("figure2", range_rule="min_max"), "c3")["size"] == (0.04, 0.06)
    assert unary(model_of("figure2"), "c2")["size"] == (0.01, 0.05)  # two sigma, sample std


def test_learning_is_deterministic():
    assert model_of("serving").to_dict() == model_of("serving").to_dict()
