"""Compilation pass 1: a scene's attribute values typed by the model's schema.

Discrete values become integer codes (-1: missing), continuous values floats (NaN:
missing), so that every constraint kind evaluates its mask with numpy. A value of the
wrong type for a continuous attribute is refused with the object and the attribute.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import KfsemError, SceneError
from ..geometry import Boxes, boxes_of
from ..model.task_model import TaskModel
from ..records import Scene

__all__ = ["SceneColumns", "scene_columns", "BLOCK_CELLS"]

#: Pair cells evaluated per block, so float temporaries stay small whatever a mask's size.
BLOCK_CELLS = 4_000_000


@dataclass(frozen=True, eq=False)
class SceneColumns:
    """A scene's attribute values typed by a model's schema."""

    scene: Scene
    codes: dict[str, np.ndarray]  # discrete attribute -> (N,) int codes, -1 missing
    vocabulary: dict[str, dict]  # discrete attribute -> (type name, value) -> code
    numbers: dict[str, np.ndarray]  # continuous attribute -> (N,) floats, NaN missing

    @functools.cached_property
    def boxes(self) -> Boxes:
        """The scene's objects as boxes, built once for every spatial relation compiled."""
        scene = self.scene
        return boxes_of(scene.positions, scene.orientations, scene.extents)

    def code_of(self, attribute: str, value: object) -> int:
        """The code of a value (-2, matching no object, when no object has it)."""
        return self.vocabulary[attribute].get((type(value).__name__, value), -2)

    @staticmethod
    def in_blocks(rows: np.ndarray, cols: np.ndarray,
                  block: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """A (len(rows), len(cols)) mask evaluated ``block(rows part)`` by block of rows,
        so that its temporaries stay a few megabytes whatever the scene's size."""
        mask = np.zeros((rows.size, cols.size), dtype=bool)
        step = max(1, BLOCK_CELLS // max(1, cols.size))
        for start in range(0, rows.size, step):
            part = rows[start:start + step]
            mask[start:start + part.size] = block(part)
        return mask


def _is_real(value: object) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float))


def scene_columns(model: TaskModel, scene: Scene, *, strict: bool = True) -> SceneColumns:
    """Type the scene's attributes by the model's schema; reject what cannot fit.

    ``strict=False`` reads a continuous attribute's non-number (a string, a bool) as
    missing instead of refusing the scene: the paper's candidate matrix does so.
    """
    if not isinstance(model, TaskModel):
        raise KfsemError(f"expected a TaskModel, got {type(model).__name__}; learn one with "
                         "kfsem_csp.learn or read a model file with kfsem_csp.load_model(path)")
    if not isinstance(scene, Scene):
        raise KfsemError(f"expected a Scene, got {type(scene).__name__}; read a scene file "
                         "with kfsem_csp.load_scene(path)")
    if scene.frame != model.frame:
        raise SceneError(
            f"scene '{scene.source or '<memory>'}' is in frame '{scene.frame}' but the model "
            f"was learned in frame '{model.frame}'; express the scene in '{model.frame}'")
    schema = tuple(model.attributes.items())
    # A scene's values never change: typed once per schema, for every call and session.
    return scene.derived(("columns", schema, strict), lambda: _typed(scene, schema, strict))


def _typed(scene: Scene, schema: tuple[tuple[str, str], ...], strict: bool) -> SceneColumns:
    codes, vocabulary, numbers = {}, {}, {}
    n = scene.n_objects
    for name, kind in schema:
        raw = scene.attributes.get(name, (None,) * n)
        distinct = dict.fromkeys(raw) if kind == "discrete" else {}
        if kind == "discrete" and set(map(type, distinct)) <= {str, type(None)}:
            # strings only (the usual case): a string never equals another type's value
            order = [v for v in distinct if v is not None]
            lookup: dict = {v: code for code, v in enumerate(order)}
            lookup[None] = -1
            codes[name] = np.fromiter(map(lookup.__getitem__, raw), dtype=np.int64, count=n)
            vocabulary[name] = {("str", v): code for code, v in enumerate(order)}
        elif kind == "discrete":
            keys = [None if v is None else (type(v).__name__, v) for v in raw]
            table = {key: code for code, key in enumerate(dict.fromkeys(
                key for key in keys if key is not None))}  # codes in order of appearance
            codes[name] = np.array([-1 if key is None else table[key] for key in keys],
                                   dtype=np.int64).reshape(n)
            vocabulary[name] = table
        elif set(map(type, raw)) <= {float, int, type(None)}:  # numbers only: no check needed
            numbers[name] = np.array([np.nan if v is None else v for v in raw],
                                     dtype=float).reshape(n)
        else:
            wrong = [i for i, v in enumerate(raw) if v is not None and not _is_real(v)]
            if wrong and strict:
                raise SceneError(
                    f"scene '{scene.source or '<memory>'}', object '{scene.object_ids[wrong[0]]}': "
                    f"attribute '{name}' is {raw[wrong[0]]!r}, but the model learned it as a "
                    "continuous attribute; write a number")
            numbers[name] = np.array([float(v) if v is not None and _is_real(v) else np.nan
                                      for v in raw], dtype=float)
    return SceneColumns(scene, codes, vocabulary, numbers)
