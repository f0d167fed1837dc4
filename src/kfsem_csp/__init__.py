"""kfsem-csp: semantic learning from keyframe demonstrations, reproduced with CP-SAT.

Learning (solver-free): :func:`load_demonstrations` -> :func:`learn` ->
:class:`TaskModel` (a networkx graph) -> :func:`save_model` / :func:`load_model`.
scipy.stats and networkx load the first time a model is learned (or its graph or
:func:`learning_report` asked for): reading a model and reproducing never load them.

Reproduction (CP-SAT): :func:`load_scene`, then :func:`solve` for one grouping
and its end-effector targets, :func:`enumerate_groupings` for all of them, and
:func:`explain` for why there is none, :func:`corrections` for the fewest learned
constraints to relax so that there is one, :func:`repairs` for the fewest changes to the
scene, :func:`all_cores` for every independent reason, and :func:`plan_repetitions` for
the most repetitions of the task in one scene. :func:`questions` asks the teacher about
what the demonstrations cannot tell from chance (``model.answered(question, yes)`` keeps
or drops it), and :func:`plausible_groupings` lists the groupings some reading of them
accepts, with their plausibility. ``objective=`` (:class:`Travel`,
:class:`BaseDistance`, :class:`NotInGoal`, :class:`Weights`) picks the cheapest grouping;
``rules=`` (:class:`Rules`) adds an operator's pins, exclusions, relaxations and
workspace. Their modules are imported the first time one of these functions is looked up,
and ortools (which loads pandas, seconds in a fresh process) only when CP-SAT is to run:
a program that only learns, or a scene the propagation search decides, never loads it.

What these functions answer (:class:`~kfsem_csp.results.Solution`, ``Groupings``,
``Explanation``, ``Corrections``, ``Repairs``, ``Cores``, ``RepetitionPlan``, the
``LearningReport`` and their parts) is documented in :mod:`kfsem_csp.results`; only
:class:`SolveStatus`, which callers compare with, is also here. The records' old names
here still work for one release, with a :class:`DeprecationWarning` (``docs/api.md``).
"""

from __future__ import annotations

import importlib
import warnings
from typing import TYPE_CHECKING, Any

from . import results
from .config import LearningConfig
from .errors import (
    InconsistentDemonstrationsError,
    InputFormatError,
    KfsemError,
    ModelFileError,
    ObjectiveError,
    ProblemTooLargeError,
    RulesError,
    SceneError,
)
from .io.inputs import demonstrations_from_dict, load_demonstrations, load_scene, scene_from_dict
from .io.model_file import load_model, model_from_dict, save_model
from .io.model_store import MissingModelError, ModelStore, StoreError
from .learn.learner import learn
from .model.answers import Question
from .model.constraints import Constraint
from .model.groups import Group, Pose
from .model.task_model import TaskModel
from .records import Demonstration, DemonstrationSet, Scene
from .reproduce.objectives import BaseDistance, NotInGoal, Travel, Weights
from .reproduce.rules import Box, Rules, Sphere, apply_rules
from .results import SolveStatus
from .verify.checker import is_valid, violations

if TYPE_CHECKING:
    from .asking import plausible_groupings, questions
    from .batch import solve_many
    from .learn.report import learning_report
    from .reproduce.cores import all_cores
    from .reproduce.corrections import corrections
    from .reproduce.explanation import explain
    from .reproduce.export import cp_model, export_cp_model
    from .reproduce.repairs import repairs
    from .reproduce.repetitions import plan_repetitions
    from .reproduce.session import Reproduction
    from .reproduce.solving import enumerate_groupings, solve

#: Public functions imported from their modules when first used: those that may run CP-SAT,
#: and the learning report (networkx, scipy.stats).
_ON_USE = {"solve": ".reproduce.solving", "enumerate_groupings": ".reproduce.solving",
           "explain": ".reproduce.explanation", "corrections": ".reproduce.corrections",
           "repairs": ".reproduce.repairs", "all_cores": ".reproduce.cores",
           "plan_repetitions": ".reproduce.repetitions", "solve_many": ".batch",
           "Reproduction": ".reproduce.session", "cp_model": ".reproduce.export",
           "export_cp_model": ".reproduce.export", "learning_report": ".learn.report",
           "questions": ".asking", "plausible_groupings": ".asking"}

#: The result records once exported here, now in kfsem_csp.results: found here for one
#: more release, with a DeprecationWarning.
_MOVED_TO_RESULTS = frozenset({
    "AddedObject", "AttributeChange", "Candidate", "Cores", "Correction", "Corrections",
    "Explanation", "Groupings", "LearningReport", "Reason", "Repair", "Repairs",
    "RepetitionPlan", "Solution", "Target"})

__all__ = [
    "Box",
    "Constraint",
    "Demonstration",
    "DemonstrationSet",
    "Group",
    "InconsistentDemonstrationsError",
    "InputFormatError",
    "KfsemError",
    "LearningConfig",
    "MissingModelError",
    "ModelFileError",
    "ModelStore",
    "ObjectiveError",
    "Travel",
    "BaseDistance",
    "NotInGoal",
    "Weights",
    "Pose",
    "ProblemTooLargeError",
    "Question",
    "Reproduction",
    "Rules",
    "RulesError",
    "Scene",
    "SceneError",
    "SolveStatus",
    "Sphere",
    "StoreError",
    "TaskModel",
    "all_cores",
    "apply_rules",
    "corrections",
    "cp_model",
    "demonstrations_from_dict",
    "enumerate_groupings",
    "explain",
    "export_cp_model",
    "is_valid",
    "learn",
    "learning_report",
    "load_demonstrations",
    "load_model",
    "load_scene",
    "model_from_dict",
    "plan_repetitions",
    "plausible_groupings",
    "questions",
    "save_model",
    "repairs",
    "scene_from_dict",
    "solve",
    "solve_many",
    "violations",
]

__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    if name in _ON_USE:
        value = getattr(importlib.import_module(_ON_USE[name], __name__), name)
        globals()[name] = value  # looked up once
        return value
    if name in _MOVED_TO_RESULTS:  # not cached: every use is told
        warnings.warn(f"kfsem_csp.{name} is deprecated and goes in the next release: "
                      f"import it from kfsem_csp.results (from kfsem_csp.results import "
                      f"{name})", DeprecationWarning, stacklevel=2)
        return getattr(results, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
