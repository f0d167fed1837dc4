"""kfsem_csp.config: LearningConfig's defaults, validation and from_dict / to_dict."""

import dataclasses
import json
import math
import re

import pytest

from kfsem_csp import KfsemError, LearningConfig
from kfsem_csp.config import Geometry

PAPER_DEFAULTS = {"w_max": 0.02, "correlation_threshold": 0.65, "range_rule": "two_sigma",
                  "range_sigmas": 2.0, "std_ddof": 1}


def test_paper_gives_the_papers_rules():
    settings = LearningConfig.paper().to_dict()
    assert {k: settings[k] for k in PAPER_DEFAULTS} == PAPER_DEFAULTS
    assert settings["sensor_noise"] == 0 and settings["correlation_p_value"] == 1
    assert settings["order_margin"] is None and settings["relevance_ratio"] is None
    assert not settings["regrasp"] and not settings["situational_evidence"]


def test_the_defaults_differ_from_the_paper_only_in_the_noise_rules():
    default, paper = LearningConfig().to_dict(), LearningConfig.paper().to_dict()
    assert {k for k in default if default[k] != paper[k]} == {
        "range_rule", "linear_tolerance_rule", "sensor_noise", "relevance_ratio",
        "correlation_p_value", "order_margin", "order_p_value", "situational_evidence",
        "situational_chance", "regrasp", "agreement", "range_normality_p_value",
        "implied_equalities"}


def test_a_stored_config_lacking_new_settings_takes_the_papers():
    old = {k: v for k, v in LearningConfig.paper().to_dict().items()
           if k not in ("sensor_noise", "regrasp")}
    assert LearningConfig.from_stored(old) == LearningConfig.paper()
    assert LearningConfig.from_stored(LearningConfig().to_dict()) == LearningConfig()


def test_a_stored_config_from_before_a_line_s_own_confidence_takes_the_ranges():
    old = LearningConfig(range_confidence=0.8).to_dict()
    del old["linear_tolerance_confidence"]
    assert LearningConfig.from_stored(old).linear_tolerance_confidence == 0.8


def test_a_stored_config_from_before_the_normality_test_takes_normal_ranges():
    old = LearningConfig().to_dict()
    del old["range_normality_p_value"]
    assert LearningConfig.from_stored(old).range_normality_p_value == 0.0  # as it was learned


def test_a_line_s_confidence_lies_strictly_between_0_and_1():
    with pytest.raises(KfsemError, match="linear_tolerance_confidence is 1.0; it must lie"):
        LearningConfig(linear_tolerance_confidence=1.0)


def test_a_switch_must_be_true_or_false():
    with pytest.raises(KfsemError, match="regrasp is 1; it must be true or false"):
        LearningConfig(regrasp=1)  # type: ignore[arg-type]


def test_to_dict_is_json_and_from_dict_gives_the_same_config():
    config = LearningConfig(range_rule="min_max", w_max=0.03, std_ddof=0)
    settings = json.loads(json.dumps(config.to_dict()))
    assert settings == config.to_dict()
    # every setting, and the per-attribute overrides only when there are some
    assert set(settings) == set(LearningConfig.stored_names()) - {"attributes"}
    assert LearningConfig.from_dict(settings) == config
    assert LearningConfig.from_dict(settings) != LearningConfig()


def test_per_attribute_overrides_judge_that_attribute_alone():
    config = LearningConfig(attributes={"size": {"w_max": 0.5, "order_margin": None}})
    assert config.for_attribute("size").w_max == 0.5
    assert config.for_attribute("size").order_margin == math.inf
    assert config.for_attribute("weight") is config and config.w_max == 0.02
    stored = json.loads(json.dumps(config.to_dict()))
    assert stored["attributes"] == {"size": {"w_max": 0.5, "order_margin": None}}
    assert LearningConfig.from_dict(stored) == config
    with pytest.raises(KfsemError, match=r"attributes\['size'\] sets \['grasp_radius'\]"):
        LearningConfig(attributes={"size": {"grasp_radius": 0.1}})
    with pytest.raises(KfsemError, match=r"in LearningConfig.attributes\['size'\]: .*w_max"):
        LearningConfig(attributes={"size": {"w_max": -1}})
    with pytest.raises(KfsemError, match="give"):
        LearningConfig(attributes=["size"])  # type: ignore[arg-type]


def test_an_override_changes_what_is_learned_for_its_attribute():
    """A w_max of 0 for size: no size range is learned; the other attributes are as before."""
    from builders import stacking_document

    import kfsem_csp as kf
    demos = kf.demonstrations_from_dict(stacking_document())
    plain = kf.learn(demos)
    free = kf.learn(demos, config=LearningConfig(attributes={"size": {"w_max": 0.0}}))
    ids = {c.id for c in plain.constraints()}
    assert {c.id for c in free.constraints()} == {i for i in ids if not i.endswith(":size")}
    assert any(i.endswith(":size") for i in ids)


def test_from_dict_takes_some_settings_and_defaults_the_rest():
    config = LearningConfig.from_dict({"next_to_distance": 0.1})
    assert config.geometry == Geometry(next_to_distance=0.1)
    assert dataclasses.replace(config, geometry=Geometry()) == LearningConfig()
    assert LearningConfig.from_dict({}) == LearningConfig()


def test_from_dict_names_unknown_settings_and_the_known_ones():
    with pytest.raises(KfsemError, match=r"unknown learning setting\(s\) \['colour', 'wmax'\]; "
                                         r"known ones are \['agreement', 'attributes', "
                                         r"'continuous_change_tolerance'"):
        LearningConfig.from_dict({"wmax": 1, "w_max": 0.03, "colour": "red"})


def test_settings_are_keywords_and_the_config_is_frozen():
    with pytest.raises(TypeError):
        LearningConfig(0.02)  # kw_only: a bare number could mean any setting
    config = LearningConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.w_max = 1.0


@pytest.mark.parametrize("change, message", [
    ({"range_rule": "median"}, r"range_rule is 'median'; use one of 'tolerance', 'two_sigma', 'min_max'"),
    ({"range_rule": None}, r"range_rule is None"),
    ({"linear_tolerance_rule": "two_sigma"},
     r"linear_tolerance_rule is 'two_sigma'; use one of 'tolerance', 'sigmas'"),
    ({"std_ddof": 2}, r"std_ddof is 2; use 0 or 1"),
    ({"min_correlation_samples": 2}, r"min_correlation_samples must be at least 3"),
    ({"w_max": -1.0}, r"LearningConfig.w_max is -1.0; it must be a number of at least 0"),
    ({"w_max": math.nan}, r"w_max is nan"),
    ({"grasp_radius": "0.08"}, r"grasp_radius is '0.08'"),
    ({"on_top_tolerance": True}, r"on_top_tolerance is True"),
    ({"std_ddof": True}, r"std_ddof is True"),
    ({"next_to_distance": None}, r"next_to_distance is None"),
])
def test_a_bad_setting_is_a_kfsem_error_naming_it(change, message):
    geometric = set(change) <= {f.name for f in dataclasses.fields(Geometry)}
    with pytest.raises(KfsemError, match=message):
        Geometry(**change) if geometric else LearningConfig(**change)
    with pytest.raises(KfsemError, match=message):
        LearningConfig.from_dict(change)


@pytest.mark.parametrize("change", [
    {"w_max": 0.0}, {"range_floor": 0}, {"std_ddof": 0}, {"min_correlation_samples": 3},
    {"range_rule": "min_max"}, {"correlation_threshold": 1.0}, {"continuous_change_tolerance": 0},
])
def test_the_edge_values_are_accepted(change):
    assert LearningConfig(**change).to_dict().items() >= change.items()


@pytest.mark.parametrize("change, message", [
    ({"min_correlation_samples": 3.5}, "min_correlation_samples is 3.5; give a whole number"),
    ({"correlation_threshold": 1.2}, "correlation_threshold is 1.2; it is a share"),
    ({"correlation_p_value": 2}, "correlation_p_value is 2; it is a share"),
    ({"range_normality_p_value": 1.5}, "range_normality_p_value is 1.5; it is a share"),
    ({"w_max": math.inf}, "w_max is infinite; give a finite number"),
])
def test_counts_shares_and_infinities_are_checked(change, message):
    with pytest.raises(KfsemError, match=re.escape(message)):
        LearningConfig(**change)
    assert LearningConfig(min_correlation_samples=3.0, order_margin=math.inf).order_margin == math.inf


def test_a_model_learned_with_overrides_saves_and_loads(tmp_path):
    from builders import stacking_document

    import kfsem_csp as kf
    config = LearningConfig(attributes={"size": {"w_max": 0.0, "order_margin": None}})
    model = kf.learn(kf.demonstrations_from_dict(stacking_document()), config=config)
    kf.save_model(model, tmp_path / "model.json")
    loaded = kf.load_model(tmp_path / "model.json")
    assert loaded == model and loaded.config == config
    with pytest.raises(kf.ModelFileError, match="attributes"):
        document = model.to_dict()
        document["graph"]["config"]["attributes"] = {"size": {"grasp_radius": 1}}
        kf.model_from_dict(document)
