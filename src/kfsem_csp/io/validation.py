"""What ``kfsem validate`` and the service's ``/api/validate`` say of a document: which
format it is and what it holds, checked by the loader its ``format`` names."""

from __future__ import annotations

from typing import Any

from ..errors import InputFormatError
from ..model.task_model import MODEL_FORMAT
from .document_checks import show
from .inputs import DEMONSTRATIONS_FORMAT, SCENE_FORMAT, demonstrations_from_dict, scene_from_dict
from .model_file import model_from_dict

__all__ = ["KNOWN_FORMATS", "document_summary"]

KNOWN_FORMATS = (DEMONSTRATIONS_FORMAT, SCENE_FORMAT, MODEL_FORMAT)


def _counted(n: int, what: str) -> str:
    return f"{n} {what}{'' if n == 1 else 's'}"


def document_summary(data: Any, source: str, shown: str | None = None) -> tuple[str, str]:
    """The format of a parsed document and what it holds (``"3 demonstrations, 12
    keyframes, 5 attributes"``), once the loader of its format has read it whole.

    Raises
    ------
    KfsemError
        The loader's error when the document is not valid; an
        :class:`~kfsem_csp.InputFormatError` when it names no format read here (``shown``,
        default ``source``, names it in the message).
    """
    fmt = data.get("format") if isinstance(data, dict) else None
    if fmt == DEMONSTRATIONS_FORMAT:
        demos = demonstrations_from_dict(data, source=source)
        keyframes = sum(d.n_keyframes for d in demos.demonstrations)
        return fmt, (f"{_counted(len(demos.demonstrations), 'demonstration')}, "
                     f"{_counted(keyframes, 'keyframe')}, "
                     f"{_counted(len(demos.attributes), 'attribute')}")
    if fmt == SCENE_FORMAT:
        return fmt, _counted(scene_from_dict(data, source=source).n_objects, "object")
    if fmt == MODEL_FORMAT:
        model = model_from_dict(data, source=source)
        return fmt, (f"{_counted(len(model.groups), 'group')}, "
                     f"{_counted(len(tuple(model.constraints())), 'constraint')}")
    if not isinstance(data, dict):
        problem = f"is {show(data)}, not a JSON object, so it is no kfsem file"
    elif "format" not in data:
        problem = "has no 'format' field"
    else:
        problem = f"has the format {show(fmt)}, which this version of kfsem-csp does not read"
    raise InputFormatError(f"file '{shown or source}' {problem}. kfsem validate reads the "
                           f"formats {', '.join(KNOWN_FORMATS)}: give the file's kind in its "
                           "'format' field")
