"""Pictures of task models and scenes (``kfsem show``); needs the ``plot`` extra.

The model is drawn as its graph: keyframe groups left to right in keyframe
order with their domains, situational groups below their anchor, and every pair
constraint as a labelled edge in its kind's style (:data:`EDGE_STYLES`, by tag), except
the kinds styled None there, such as "different objects", counted in the title. A scene is
drawn from above: every object's footprint, the chosen objects marked with their groups and
the end-effector targets, or, for a scene with no grouping, the closest candidates and what
rejected them.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import KfsemError
from .io.outputs import write_bytes_atomically
from .model.constraints import PairConstraint
from .model.task_model import TaskModel
from .records import Scene

__all__ = ["draw", "object_colour"]



def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise KfsemError("drawing needs matplotlib, which is not installed; install the "
                         "plot extra: pip install 'kfsem-csp[plot]'") from None
    return plt


def _layout(model: TaskModel) -> dict[str, tuple[float, float]]:
    """Keyframe groups in a row; each anchor's situational groups side by side below it
    (a container's mate below its container, to the left)."""
    positions: dict[str, tuple[float, float]] = {}
    column = 0
    for name in model.groups:
        if model.group(name).role != "situational":
            positions[name] = (3.2 * column, 0.0)
            column += 1
    by_anchor: dict[str, list[str]] = {}
    for name in model.groups:
        group = model.group(name)
        if group.role == "situational" and group.anchor is not None:
            by_anchor.setdefault(group.anchor, []).append(name)
    for anchor, names in by_anchor.items():  # an anchor comes before its groups
        x, y = positions[anchor]
        # a mate's box to the left of its container's, so that the edges from the keyframe
        # groups to it bow past the container instead of through it
        aside = -2.2 if model.group(anchor).role == "situational" else 0.0
        for k, name in enumerate(names):
            positions[name] = (x + aside + 2.8 * (k - (len(names) - 1) / 2), y - 2.8)
    return positions


def _node_text(model: TaskModel, name: str) -> str:
    group = model.group(name)
    if group.role == "initial":
        return f"{name}\ninitial scene"
    title = f"{name} {group.action or 'situational'}"
    if group.role == "keyframe" and group.frame == "base":
        title += " (base frame)"
    return "\n".join([title, *(c.label() for c in group.domains)])


#: Colour and line style of a kind's edge, by its tag; None: not drawn (counted instead).
#: A kind not listed is drawn in grey.
EDGE_STYLES: dict[str, tuple[str, str] | None] = {
    "equal": ("tab:blue", "-"), "linear": ("tab:orange", "-"), "order": ("tab:brown", "-"),
    "relation": ("tab:green", "-"), "same_object": ("tab:purple", "--"),
    "distinct_object": None}
#: How far a kind's drawn edge bulges sideways (0: straight), by its tag; else 0.25.
EDGE_BENDS: dict[str, float] = {"relation": 0.0}


def _style(constraint: PairConstraint) -> tuple[str, str] | None:
    return EDGE_STYLES.get(constraint.tag, ("tab:grey", "-"))


def _edges(model: TaskModel) -> dict[tuple[str, str], list[PairConstraint]]:
    """Drawn edges merged per pair of groups (several constraints, one arrow)."""
    merged: dict[tuple[str, str], list[PairConstraint]] = {}
    for c in model.constraints():
        if isinstance(c, PairConstraint) and _style(c) is not None:
            merged.setdefault((c.source, c.target), []).append(c)
    return merged


def _undrawn(model: TaskModel) -> list[str]:
    """One line per kind of constraint the picture leaves out, with how many there are."""
    counted: dict[type[PairConstraint], int] = {}
    for c in model.constraints():
        if isinstance(c, PairConstraint) and _style(c) is None:
            counted[type(c)] = counted.get(type(c), 0) + 1
    return [f"{kind.count_line(count)} (not drawn)" for kind, count in counted.items()]


def _curve(start: np.ndarray, end: np.ndarray, bend: float, points: int = 41) -> np.ndarray:
    """A quadratic Bezier from start to end bulging sideways by ``bend`` x its length."""
    delta = end - start
    control = (start + end) / 2 + bend * np.array([delta[1], -delta[0]])
    t = np.linspace(0.0, 1.0, points)[:, None]
    return (1 - t) ** 2 * start + 2 * (1 - t) * t * control + t ** 2 * end


def _draw_model(ax, model: TaskModel) -> None:
    positions = _layout(model)
    drawn = [np.array(list(positions.values()))]
    for (u, v), constraints in _edges(model).items():
        color, style = _style(constraints[0]) or ("black", "-")
        start, end = np.array(positions[u]), np.array(positions[v])
        bend = EDGE_BENDS.get(constraints[0].tag, 0.25)
        level = abs(end[1] - start[1]) < 0.1 and bend
        if level:  # between boxes side by side: bulge below them, so the label clears both
            bend = max(abs(bend), 2.4 / float(np.linalg.norm(end - start))) \
                * (1.0 if end[0] > start[0] else -1.0)
        curve = _curve(start, end, bend)
        drawn.append(curve)
        ax.plot(curve[6:-6, 0], curve[6:-6, 1], color=color, linestyle=style, linewidth=1)
        ax.annotate("", xy=curve[-6], xytext=curve[-8],
                    arrowprops={"arrowstyle": "->", "color": color})
        ax.text(*curve[len(curve) // 2], "\n".join(c.label() for c in constraints),
                color=color, fontsize=7, ha="center", va="center", zorder=6,  # over the boxes
                bbox={"boxstyle": "round,pad=0.1", "facecolor": "white", "edgecolor": color,
                      "linewidth": 0.4})
    for name, (x, y) in positions.items():
        kind = model.group(name).role
        face = {"initial": "whitesmoke", "keyframe": "lightyellow", "situational": "honeydew"}[kind]
        ax.text(x, y, _node_text(model, name), ha="center", va="center", fontsize=7, zorder=4,
                bbox={"boxstyle": "round", "facecolor": face, "edgecolor": "grey"})
    ax.set_title("; ".join([f"task model: {len(model.groups)} groups", *_undrawn(model)]),
                 fontsize=9)
    points = np.concatenate(drawn)
    ax.set_xlim(points[:, 0].min() - 1.8, points[:, 0].max() + 1.8)
    ax.set_ylim(points[:, 1].min() - 1.2, points[:, 1].max() + 1.5)
    ax.axis("off")


def _footprint(scene: Scene, i: int) -> np.ndarray:
    hx, hy = scene.extents[i, :2] / 2
    corners = np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]])
    return Rotation.from_quat(scene.orientations[i]).apply(corners)[:, :2] + scene.positions[i, :2]


#: Colour names scenes use that CSS and matplotlib do not know, and what to draw them as.
_COLOURS = {"light brown": "#c8a27a", "dark brown": "#6b4423", "light blue": "#9ecae1",
            "dark green": "#2e7d32"}


def object_colour(scene: Scene, i: int) -> str | None:
    """Object i's own colour (its ``color`` attribute) as a CSS colour name; None if none."""
    value = scene.attributes.get("color", (None,) * scene.n_objects)[i]
    if not isinstance(value, str):
        return None
    return _COLOURS.get(value.lower(), value.lower().replace(" ", ""))


def _face(scene: Scene, i: int) -> str:
    """The object's own colour, or light grey when it has none matplotlib knows."""
    from matplotlib.colors import is_color_like

    name = object_colour(scene, i)
    return name if name is not None and is_color_like(name) else "lightgrey"


def _solution(model: TaskModel, scene: Scene, grouping: int | None):
    from .reproduce.solving import enumerate_groupings, solve  # loads the solver

    if grouping is None:
        return solve(model, scene)
    if isinstance(grouping, bool) or not isinstance(grouping, int) or grouping < 1:
        raise KfsemError(f"grouping is {grouping!r}; give a positive whole number (1: the first)")
    found = list(enumerate_groupings(model, scene, limit=grouping))
    if len(found) < grouping:
        raise KfsemError(f"the scene has {len(found)} grouping(s), so there is no grouping "
                         f"{grouping}; give one from 1 to {len(found)}")
    return found[-1]


def _draw_scene(ax, model: TaskModel, scene: Scene, highlights: Mapping[str, str],
                grouping: int | None = None) -> None:
    from matplotlib.patches import Polygon

    solution = _solution(model, scene, grouping)
    marks: dict[str, list[str]] = {}
    notes: dict[str, str] = {}
    if solution.feasible:
        for group, object_id in solution.assignment.items():
            marks.setdefault(object_id, []).append(group)
        title = ("scene from above: chosen objects (group names) and targets (x)"
                 + ("" if grouping is None else f", grouping {grouping}"))
    elif solution.explanation is not None:
        for group, candidates in solution.explanation.closest.items():
            for c in candidates[:1]:
                notes.setdefault(c.object_id, f"{group}? {c.reason}")
        title = "scene from above: no grouping; the closest candidate per group and why"
    if highlights:
        title += "; changed objects outlined"
    order = np.argsort(-scene.extents[:, 0] * scene.extents[:, 1], kind="stable")  # large first
    for i in order:
        object_id = scene.object_ids[i]
        chosen = object_id in marks or object_id in notes
        ax.add_patch(Polygon(_footprint(scene, i), closed=True, alpha=0.8 if chosen else 0.35,
                             facecolor=_face(scene, i),
                             edgecolor="tab:blue" if object_id in highlights else
                             ("tab:red" if object_id in notes else "black"),
                             linewidth=2.0 if object_id in highlights or chosen else 0.6))
        label = object_id + (f" [{', '.join(marks[object_id])}]" if object_id in marks else "")
        # Labels sit over everything (boxes, crosses) on a white ground, so none is hidden.
        ground = {"boxstyle": "round,pad=0.1", "facecolor": "white", "alpha": 0.8,
                  "edgecolor": "none"}
        if scene.extents[i, 0] * scene.extents[i, 1] > 0.01:  # a container: label its edge
            corner = _footprint(scene, i)
            ax.text(corner[:, 0].min(), corner[:, 1].max(), label, fontsize=6, va="bottom",
                    zorder=6, bbox=ground)
        else:
            ax.text(scene.positions[i, 0], scene.positions[i, 1] - scene.extents[i, 1] / 2,
                    label, fontsize=5, ha="center", va="top", zorder=6, bbox=ground)
        if object_id in notes:
            ax.text(scene.positions[i, 0], scene.positions[i, 1] - 0.03, notes[object_id][:70],
                    fontsize=5, ha="center", va="top", color="tab:red")
        if object_id in highlights:
            ax.text(scene.positions[i, 0], scene.positions[i, 1] + 0.03,
                    highlights[object_id][:70], fontsize=5, ha="center", va="bottom",
                    color="tab:blue")
    for target in solution.targets:  # under the labels
        ax.plot(target.position[0], target.position[1], "x", color="black", markersize=5,
                zorder=5)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.1)
    ax.set_xlabel(f"x (m, {scene.frame})")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)


def draw(model: TaskModel, output: str | Path, *, scene: Scene | None = None,
         highlights: Mapping[str, str] | None = None, grouping: int | None = None) -> None:
    """Draw a task model (and, given a scene, the scene solved or explained) to a file.

    The format follows the file name: ``.png`` or ``.svg``. ``highlights``: object id ->
    a note, drawn outlined with the note beside it (a repair's changed objects).
    ``grouping``: draw the scene's N-th grouping in the documented order (default: the
    first, as ``solve`` gives it). Objects are drawn in their own ``color``.
    """
    suffix = Path(output).suffix.lower()
    if suffix not in (".png", ".svg"):
        raise KfsemError(f"cannot draw to '{output}': give a file name ending in .png or .svg")
    plt = _pyplot()
    columns = 2 if scene is not None else 1
    width = max(6.0, 2.2 * len([g for g in model.groups
                                if model.group(g).role != "situational"]))
    figure, axes = plt.subplots(1, columns, figsize=(width + 6.0 * (columns - 1), 5.5),
                                squeeze=False)
    _draw_model(axes[0][0], model)
    if scene is not None:
        _draw_scene(axes[0][1], model, scene, highlights or {}, grouping)
    figure.tight_layout()
    picture = io.BytesIO()  # drawn in memory, then written whole: never half a file
    try:
        figure.savefig(picture, format=suffix[1:], dpi=130)
    finally:
        plt.close(figure)
    write_bytes_atomically(output, picture.getvalue())
