"""Issue 25, "one declarative validation": the one point parser, the one error ``Place``,
the reproduction geometry record and ``LearningConfig``'s checks from one table.

Hostile inputs that one of the three old point parsers took and another refused are
refused by every one now, the same way.
"""

from __future__ import annotations

import json
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

from kfsem_csp import (
    InputFormatError,
    KfsemError,
    LearningConfig,
    ModelFileError,
    ObjectiveError,
    RulesError,
    Scene,
    records,
)
from kfsem_csp.errors import Place
from kfsem_csp.reproduce.objectives import BaseDistance, Travel
from kfsem_csp.reproduce.rules import Box, Sphere

STRING_AND_BOOL = ("1", True, 0)


@pytest.mark.parametrize("make, error", [
    (lambda p: Travel(start=p), ObjectiveError),
    (lambda p: BaseDistance(base=p), ObjectiveError),
    (lambda p: Box(low=p, high=(2, 2, 2)), RulesError),
    (lambda p: Sphere(centre=p, radius=1.0), RulesError),
], ids=["travel_start", "base_distance_base", "box_low", "sphere_centre"])
def test_a_point_of_a_string_and_a_bool_is_refused_everywhere(make, error):
    with pytest.raises(error, match=r"is \('1', True, 0\); give three numbers \(x, y, z\)"):
        make(STRING_AND_BOOL)


@pytest.mark.parametrize("value", ["123", b"123", (np.True_, 0, 0), (1, 2), (1, 2, 3, 4), 7])
def test_values_that_are_no_three_numbers_are_refused_by_the_one_parser(value):
    with pytest.raises(ObjectiveError, match="give three numbers"):
        records.point(value, "Travel.start", ObjectiveError)
    with pytest.raises(ObjectiveError, match="give three numbers"):
        Travel(start=value)


def test_every_point_reader_refuses_a_non_finite_coordinate_alike():
    for make in (lambda p: Travel(start=p), lambda p: Box(low=p, high=(2, 2, 2))):
        with pytest.raises((ObjectiveError, RulesError),
                           match=r"is \(0.0, inf, 0.0\); every coordinate must be a finite"):
            make((0, float("inf"), 0))


def test_points_of_numbers_read_alike_whatever_holds_them():
    expected = (1.0, 2.0, 3.0)
    for value in ((1, 2, 3), [1.0, 2.0, 3.0], np.array([1, 2, 3]), np.array([1, 2, 3], dtype=np.float32)):
        assert Travel(start=value).start == expected
        assert Box(low=value, high=(4, 4, 4)).low == expected
        assert type(Travel(start=value).start[0]) is float


def test_the_cli_reads_its_points_with_the_one_parser(capsys):
    from kfsem_csp.cli import main

    root = Path(__file__).resolve().parent.parent
    for text in ("0,0", "a,b,c", "0,nan,0"):
        code = main(["solve", str(root / "models" / "stacking.json"),
                     str(root / "instances" / "stacking" / "scenes" / "two_pairs.json"),
                     "--objective", "travel", "--start", text])
        assert code == 2 and "write X,Y,Z" in capsys.readouterr().err


# ------------------------------------------------------------------- one error Place


def test_an_input_error_carries_its_place_as_a_record():
    from builders import stacking_document

    from kfsem_csp.io.inputs import demonstrations_from_dict

    document = stacking_document()
    document["demonstrations"][0]["keyframes"][1]["objects"][0]["pose"]["orientation"]["w"] = 0.5
    with pytest.raises(InputFormatError) as caught:
        demonstrations_from_dict(document, source="demos.json")
    place = caught.value.place
    assert (place.file, place.demonstration, place.keyframe, place.object_id) == (
        "demos.json", "demo 1", 2, "A")
    assert str(caught.value).startswith(place.describe() + ": ")


def test_a_record_error_names_its_field_in_its_place():
    with pytest.raises(InputFormatError) as caught:
        Scene(object_ids=("A", "A"), positions=np.zeros((2, 3)), orientations=np.tile(
            [0.0, 0, 0, 1], (2, 1)), extents=np.ones((2, 3)), attributes={})
    assert (caught.value.place.header, caught.value.place.field) == ("Scene", "object_ids")
    assert str(caught.value) == "Scene, field 'object_ids': 'A' appears twice. Ids must be distinct"


def test_a_model_file_error_carries_its_document_path():
    from kfsem_csp.io.model_file import model_from_dict

    root = Path(__file__).resolve().parent.parent
    data = json.loads((root / "models" / "stacking.json").read_text())
    data["nodes"][1]["frame"] = "moon"
    with pytest.raises(ModelFileError) as caught:
        model_from_dict(data, source="m.json")
    place = caught.value.place
    assert place.header == "model file 'm.json'" and place.parts
    assert str(caught.value).startswith(f"model file 'm.json': {', '.join(place.parts)}: ")


def test_an_error_without_a_place_has_the_empty_one_and_places_survive_pickling():
    assert KfsemError("plain").place == Place()
    error = Place(file="d.json", keyframe=3, error=InputFormatError).fail("bad", "Fix it")
    copy = pickle.loads(pickle.dumps(error))
    assert type(copy) is InputFormatError and str(copy) == str(error) == (
        "file 'd.json', keyframe 3: bad. Fix it")
    assert copy.place == error.place


# ------------------------------------------------------- the geometry record and its checks


def test_an_old_model_file_reads_its_geometry_from_the_flat_config():
    import kfsem_csp as kf
    from kfsem_csp.config import Geometry

    root = Path(__file__).resolve().parent.parent
    stored = json.loads((root / "models" / "stacking.json").read_text())["graph"]["config"]
    model = kf.load_model(root / "models" / "stacking.json")
    assert model.config.geometry == Geometry(
        next_to_distance=stored["next_to_distance"], on_top_tolerance=stored["on_top_tolerance"],
        sensor_noise=stored["sensor_noise"])
    assert not hasattr(model.config, "sensor_noise")  # one name, in one record
    assert model.config.to_dict() == {k: v for k, v in stored.items()}  # written back the same


def test_a_stored_config_without_geometry_takes_the_papers():
    from kfsem_csp.config import Geometry

    old = {k: v for k, v in LearningConfig().to_dict().items()
           if k not in ("next_to_distance", "on_top_tolerance", "sensor_noise")}
    assert LearningConfig.from_stored(old).geometry == Geometry(sensor_noise=0.0)


def test_the_geometry_record_checks_its_own_settings():
    from kfsem_csp.config import Geometry

    with pytest.raises(KfsemError, match=r"^Geometry.sensor_noise is -0.1; it must be a number"):
        Geometry(sensor_noise=-0.1)
    with pytest.raises(KfsemError, match=r"^Geometry.next_to_distance is infinite; give a finite "
                                         r"number$"):
        Geometry(next_to_distance=float("inf"))
    with pytest.raises(KfsemError, match="LearningConfig.geometry is 0.05; give"):
        LearningConfig(geometry=0.05)  # type: ignore[arg-type]


@pytest.mark.parametrize("value", [None, "3", [3]])
def test_a_non_number_count_is_a_kfsem_error_not_a_type_error(value):
    with pytest.raises(KfsemError, match=f"min_correlation_samples is {re.escape(repr(value))}"):
        LearningConfig(min_correlation_samples=value)


# ----------------------------------------- rules and objectives: each field declares its reader


def test_every_field_of_the_rules_and_objectives_declares_how_it_is_read():
    import dataclasses

    from kfsem_csp.reproduce.objectives import NotInGoal, Weights
    from kfsem_csp.reproduce.rules import Rules

    for record in (Rules, Box, Sphere, Travel, BaseDistance, NotInGoal, Weights):
        assert all(callable(f.metadata.get("read")) for f in dataclasses.fields(record)), record


def test_a_replaced_field_is_read_again():
    import dataclasses

    from kfsem_csp.reproduce.rules import Rules

    with pytest.raises(ObjectiveError, match="Travel.start is"):
        dataclasses.replace(Travel(), start=STRING_AND_BOOL)
    with pytest.raises(RulesError, match="every item must be a non-empty string id"):
        dataclasses.replace(Rules(), exclude=["O1", ""])
    assert dataclasses.replace(Rules(), exclude="O1").exclude == frozenset({"O1"})
