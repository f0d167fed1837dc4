"""An interactive 3-D view of a solved or explained scene (``kfsem show --3d``).

One self-contained HTML file (plotly, the ``view`` extra; the plotly script is inlined, so
the file opens offline): every object a box in its own colour, the chosen objects labelled
with their groups, every end-effector target as three short axes (x red, y green, z blue)
with its gripper command, and, when the scene has no grouping, the closest candidates
outlined in red with what rejected them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import KfsemError
from .io.outputs import write_bytes_atomically
from .model.task_model import TaskModel
from .plot import _solution as nth_grouping  # the N-th grouping, as draw() finds it
from .plot import object_colour
from .records import Scene
from .results import Solution, Target

__all__ = ["scene_figure", "write_scene_html"]

_AXIS = 0.05  # the length (m) of a target's drawn axes
_FALLBACK = "#b0b0b0"

# The 12 triangles of a box, over its 8 corners numbered by (x, y, z) bits.
_TRIANGLES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                       [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


def _go():
    try:
        import plotly.graph_objects as go
    except ImportError:
        raise KfsemError("the 3-D view needs plotly, which is not installed; install the view "
                         "extra: pip install 'kfsem-csp[view]'") from None
    return go


def _corners(scene: Scene, i: int) -> np.ndarray:
    half = scene.extents[i] / 2
    bits = np.array([[(k >> 2) & 1, (k >> 1) & 1, k & 1] for k in range(8)], dtype=float)
    local = (bits * 2 - 1) * half
    return Rotation.from_quat(scene.orientations[i]).apply(local) + scene.positions[i]


def _colour(scene: Scene, i: int) -> str:
    return object_colour(scene, i) or _FALLBACK


def _marks(solution: Solution) -> tuple[dict[str, list[str]], dict[str, str]]:
    """Object id -> its groups (a grouping), and object id -> why it was rejected."""
    groups: dict[str, list[str]] = {}
    notes: dict[str, str] = {}
    for group, object_id in solution.assignment.items():
        groups.setdefault(object_id, []).append(group)
    if solution.explanation is not None:
        for group, candidates in solution.explanation.closest.items():
            for candidate in candidates[:1]:
                notes.setdefault(candidate.object_id, f"{group}? {candidate.reason}")
    return groups, notes


def _axes(go, target: Target) -> list:
    turn = Rotation.from_quat(target.orientation)
    origin = np.asarray(target.position)
    traces = []
    for axis, colour in zip(np.eye(3), ("red", "green", "blue")):
        end = origin + turn.apply(axis) * _AXIS
        traces.append(go.Scatter3d(x=[origin[0], end[0]], y=[origin[1], end[1]],
                                   z=[origin[2], end[2]], mode="lines", showlegend=False,
                                   line={"color": colour, "width": 6}, hoverinfo="skip"))
    traces.append(go.Scatter3d(
        x=[origin[0]], y=[origin[1]], z=[origin[2] + _AXIS * 1.2], mode="text",
        text=[f"{target.group}: {'close' if target.gripper == 'closed' else 'open'}"],
        showlegend=False, hoverinfo="skip"))
    return traces


def scene_figure(model: TaskModel, scene: Scene, solution: Solution | None = None):
    """The plotly figure of ``scene``, solved with ``model`` (or with ``solution``)."""
    go = _go()
    if solution is None:
        from .reproduce.solving import solve  # the solver loads only when a scene is shown
        solution = solve(model, scene)
    groups, notes = _marks(solution)
    traces: list = []
    for i, object_id in enumerate(scene.object_ids):
        corners = _corners(scene, i)
        chosen = object_id in groups
        label = object_id + (f" [{', '.join(groups[object_id])}]" if chosen else "")
        if object_id in notes:
            label += f" - {notes[object_id][:80]}"
        traces.append(go.Mesh3d(
            x=corners[:, 0], y=corners[:, 1], z=corners[:, 2], i=_TRIANGLES[:, 0],
            j=_TRIANGLES[:, 1], k=_TRIANGLES[:, 2], color=_colour(scene, i),
            opacity=0.9 if chosen else (0.6 if object_id in notes else 0.35),
            name=label, hovertext=label, hoverinfo="text", showlegend=False))
        if chosen or object_id in notes:
            top = corners[:, 2].max()
            traces.append(go.Scatter3d(
                x=[scene.positions[i, 0]], y=[scene.positions[i, 1]], z=[top + 0.01],
                mode="text", text=[label], showlegend=False, hoverinfo="skip",
                textfont={"color": "darkred" if object_id in notes else "black"}))
    for target in solution.targets:
        traces.extend(_axes(go, target))
    status = ("a grouping" if solution.feasible else
              "no grouping: the closest candidates and why" if solution.explanation else
              solution.status.value)
    figure = go.Figure(traces)
    figure.update_layout(
        title=f"{Path(scene.source).name if scene.source else 'scene'}: {status}",
        scene={"aspectmode": "data", "xaxis_title": f"x (m, {scene.frame})",
               "yaxis_title": "y (m)", "zaxis_title": "z (m)"},
        margin={"l": 0, "r": 0, "t": 40, "b": 0})
    return figure


def write_scene_html(model: TaskModel, scene: Scene, output: str | Path, *,
                     solution: Solution | None = None, grouping: int | None = None) -> None:
    """Write the 3-D view to one self-contained HTML file (written whole, never half).

    The scene is shown with ``solution``, or solved with ``model``: its ``grouping``-th
    grouping in the documented order (default: the first, as ``solve`` gives it).
    """
    if Path(output).suffix.lower() not in (".html", ".htm"):
        raise KfsemError(f"cannot write the 3-D view to '{output}': give a file name ending "
                         "in .html")
    if solution is not None and grouping is not None:
        raise KfsemError("give a solution or a grouping number to show, not both")
    if grouping is not None:
        solution = nth_grouping(model, scene, grouping)
    figure = scene_figure(model, scene, solution)
    html = figure.to_html(include_plotlyjs=True, full_html=True)
    write_bytes_atomically(output, html.encode("utf-8"))
