"""File safety: outputs that never replace an input or (without ``--force``) a file, and
inputs read from a path or from standard input (``-``) under the same rules."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from ..errors import KfsemError
from ..io.inputs import (
    SCENE_FORMAT,
    _read_json,
    demonstrations_from_dict,
    load_scene,
    parse_document,
    scene_from_dict,
)
from ..io.json_text import JsonTextProblem, read_input_text
from ..io.model_file import load_model, model_from_text
from ..model.task_model import MODEL_FORMAT, TaskModel
from ..records import DemonstrationSet, Scene

T = TypeVar("T")


def _same_file(a: str | Path, b: str | Path) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve() or os.path.samefile(a, b)
    except OSError:
        return False


def _check_output(output: str, inputs: list[str | None], force: bool) -> None:
    """Refuse to overwrite an input, or an existing file without ``--force``."""
    for given in inputs:
        if given is not None and given != "-" and _same_file(output, given):
            raise KfsemError(f"the output '{output}' is also an input of this command; "
                             "write the output to another file")
    if Path(output).exists() and not force:
        raise KfsemError(f"'{output}' exists already; pass --force to replace it, or choose "
                         "another output file")


_STDIN = "<stdin>"


def _read(path: str, from_path: Callable[[str], T], from_text: Callable[[str], T]) -> T:
    """Load ``path`` with a loader, or standard input when the path is ``-``.

    Standard input is parsed by the same readers as files, so it is held to the
    same rules (a key written twice, deep nesting, over-long numbers, the size limit).
    """
    if path == "-":
        try:  # bytes, bounded as files are (a test may give text without a buffer)
            text = read_input_text(getattr(sys.stdin, "buffer", sys.stdin))
        except JsonTextProblem as problem:
            what = (f"is not UTF-8 text (byte 0x{problem.byte:02x} at line {problem.line}, "
                    f"column {problem.column})" if problem.reason == "encoding"
                    else f"is {problem.detail}")
            raise KfsemError(f"standard input {what}; pipe in a kfsem JSON file") from None
        return from_text(text)
    return from_path(path)


def _scene_text(text: str) -> Scene:
    return scene_from_dict(parse_document(text, _STDIN), source=_STDIN)


def _demonstrations_text(text: str) -> DemonstrationSet:
    return demonstrations_from_dict(parse_document(text, _STDIN), source=_STDIN)


def _model_text(text: str) -> TaskModel:
    return model_from_text(text, source=_STDIN)


def _model_and_scene(args: argparse.Namespace) -> tuple[TaskModel, Scene]:
    if args.model == "-" and args.scene == "-":
        raise KfsemError("only one of MODEL and SCENE can be read from standard input ('-')")
    try:
        model = _read(args.model, load_model, _model_text)
    except KfsemError:
        if _format_of(args.model) == SCENE_FORMAT and _format_of(args.scene) == MODEL_FORMAT:
            raise KfsemError(f"'{args.model}' is a scene and '{args.scene}' a task model: the "
                             f"model comes first, kfsem {args.command} MODEL SCENE") from None
        raise
    return model, _read(args.scene, load_scene, _scene_text)


def _format_of(path: str) -> object:
    """The ``format`` field of a JSON or YAML file, or None when there is none to read."""
    if path == "-":
        return None
    try:
        data = _read_json(path)[0]
    except KfsemError:
        return None
    return data.get("format") if isinstance(data, dict) else None


def _mapping_file(path: str, what: str) -> dict[str, Any]:
    """A JSON or YAML file holding one mapping (a sidecar, a schema), read as every input is."""
    data = _read_json(path)[0]
    if not isinstance(data, dict):
        raise KfsemError(f"{what} file '{path}' holds {type(data).__name__}, not a mapping")
    return data
