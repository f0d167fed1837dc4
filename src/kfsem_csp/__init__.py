"""kfsem-csp: semantic learning from keyframe demonstrations, reproduced with CP-SAT.

Learning (solver-free): :func:`load_demonstrations` -> :func:`learn` ->
:class:`TaskModel` (a networkx graph) -> :func:`save_model` / :func:`load_model`.

Reproduction (CP-SAT): :func:`load_scene`, then :func:`solve` for one grouping
and its end-effector targets, :func:`enumerate_groupings` for all of them, and
:func:`explain` for why there is none.
"""

from .config import LearningConfig
from .errors import (
    InconsistentDemonstrationsError,
    InputFormatError,
    KfsemError,
    ModelFileError,
    SceneError,
)
from .io.inputs import load_demonstrations, load_scene
from .io.model_file import load_model, save_model
from .learn.learner import learn
from .model.task_model import Constraint, TaskModel
from .records import Demonstration, DemonstrationSet, Scene
from .reproduce.explanation import Candidate, Explanation, explain
from .reproduce.solving import Groupings, Solution, SolveStatus, Target, enumerate_groupings, solve

__all__ = [
    "Candidate",
    "Constraint",
    "Demonstration",
    "DemonstrationSet",
    "Explanation",
    "Groupings",
    "InconsistentDemonstrationsError",
    "InputFormatError",
    "KfsemError",
    "LearningConfig",
    "ModelFileError",
    "Scene",
    "SceneError",
    "Solution",
    "SolveStatus",
    "Target",
    "TaskModel",
    "enumerate_groupings",
    "explain",
    "learn",
    "load_demonstrations",
    "load_model",
    "load_scene",
    "save_model",
    "solve",
]

__version__ = "0.1.0"
