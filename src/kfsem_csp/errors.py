"""The error tree: every error raised for bad input is a :class:`KfsemError`."""

from __future__ import annotations

__all__ = [
    "KfsemError",
    "InputFormatError",
    "InconsistentDemonstrationsError",
    "ModelFileError",
    "SceneError",
    "ProblemTooLargeError",
    "RulesError",
    "ObjectiveError",
    "location",
]


class KfsemError(ValueError):
    """Base class of every error kfsem-csp raises for bad input or bad use."""


class InputFormatError(KfsemError):
    """A demonstrations or scene file does not follow ``docs/formats.md``."""


class InconsistentDemonstrationsError(KfsemError):
    """The demonstrations load, but cannot be learned from together."""


class ModelFileError(KfsemError):
    """A task-model file is unreadable, of an unknown version, or inconsistent."""


class SceneError(KfsemError):
    """A scene does not fit the task model it is reproduced with."""


class ProblemTooLargeError(KfsemError):
    """A scene would need more memory than kfsem-csp allows itself; refused before trying."""


class RulesError(KfsemError):
    """An operator rule (a pin, an exclusion, a relaxation, a workspace) does not fit the
    task model or the scene, or a model with rules is used where only a learned one can be."""


class ObjectiveError(KfsemError):
    """An objective that cannot be used: a bad number or point, an unknown object."""


def location(
    *,
    file: object = None,
    demonstration: str | None = None,
    keyframe: int | None = None,
    object_id: str | None = None,
) -> str:
    """Describe where in the input something was found, e.g. for error messages.

    Keyframes are numbered from 1 as a person counts them in the file.
    """
    parts = []
    if file is not None:
        parts.append(f"file '{file}'")
    if demonstration is not None:
        parts.append(f"demonstration '{demonstration}'")
    if keyframe is not None:
        parts.append(f"keyframe {keyframe}")
    if object_id is not None:
        parts.append(f"object '{object_id}'")
    return ", ".join(parts) if parts else "the input"
