"""kfsem-csp: semantic learning from keyframe demonstrations, reproduced with CP-SAT.

Learning (solver-free): :func:`load_demonstrations` -> :func:`learn` ->
:class:`TaskModel` (a networkx graph) -> :func:`save_model` / :func:`load_model`.
"""

from .config import LearningConfig
from .errors import (
    InconsistentDemonstrationsError,
    InputFormatError,
    KfsemError,
    ModelFileError,
    SceneError,
)
from .learn import learn
from .loading import load_demonstrations, load_scene
from .modelfile import load_model, save_model
from .records import Demonstration, DemonstrationSet, Scene
from .taskmodel import Constraint, TaskModel

__all__ = [
    "Constraint",
    "Demonstration",
    "DemonstrationSet",
    "InconsistentDemonstrationsError",
    "InputFormatError",
    "KfsemError",
    "LearningConfig",
    "ModelFileError",
    "Scene",
    "SceneError",
    "TaskModel",
    "learn",
    "load_demonstrations",
    "load_model",
    "load_scene",
    "save_model",
]

__version__ = "0.1.0"
