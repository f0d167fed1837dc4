"""kfsem_csp.errors: the error tree (every error a KfsemError and a ValueError) and Place."""

import pytest

import kfsem_csp
from kfsem_csp import (
    InconsistentDemonstrationsError,
    InputFormatError,
    KfsemError,
    ModelFileError,
    ObjectiveError,
    ProblemTooLargeError,
    RulesError,
    SceneError,
)
from kfsem_csp.errors import Place
from kfsem_csp.errors import __all__ as ERRORS_ALL

ERRORS = [InputFormatError, InconsistentDemonstrationsError, ModelFileError, SceneError,
          ProblemTooLargeError, RulesError, ObjectiveError]


def test_the_base_is_a_value_error():
    """docs/formats.md: "a KfsemError, itself a ValueError"."""
    assert issubclass(KfsemError, ValueError)
    assert KfsemError.__bases__ == (ValueError,)


@pytest.mark.parametrize("error", ERRORS, ids=lambda e: e.__name__)
def test_every_error_is_a_kfsem_error_and_a_value_error(error):
    assert error.__bases__ == (KfsemError,)  # directly below the base: a flat tree
    with pytest.raises(ValueError, match="^what went wrong$"):
        raise error("what went wrong")


def test_every_error_class_of_the_module_is_public_and_in_the_tree():
    classes = [getattr(kfsem_csp.errors, name) for name in ERRORS_ALL
               if isinstance(getattr(kfsem_csp.errors, name), type) and name != "Place"]
    assert sorted(c.__name__ for c in classes) == sorted(e.__name__ for e in [KfsemError, *ERRORS])
    for cls in classes:
        assert cls.__name__ in kfsem_csp.__all__ and getattr(kfsem_csp, cls.__name__) is cls
        assert cls.__doc__  # each says when it is raised


@pytest.mark.parametrize("where, expected", [
    ({}, "the input"),
    ({"file": "scene.json"}, "file 'scene.json'"),
    ({"keyframe": 1}, "keyframe 1"),
    ({"file": "d.json", "demonstration": "demo 1", "keyframe": 2, "object_id": "A"},
     "file 'd.json', demonstration 'demo 1', keyframe 2, object 'A'"),
    ({"demonstration": "", "object_id": "O1"}, "demonstration '', object 'O1'"),
])
def test_a_place_names_each_given_part_in_order(where, expected):
    assert Place(**where).describe() == expected
