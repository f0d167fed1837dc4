"""An interactive 3-D view of a solved or explained scene (``kfsem show --3d``).

One HTML page (plotly, the ``view`` extra) of a fixed size (:data:`SIZE`), its plotly
script inlined by default, so the file opens offline, or loaded from plotly's CDN or a local
copy to keep the file small. Every object is a solid in its own colour, of its extent and
pose: a cylinder or an ellipsoid when its ``shape`` (else its ``instance``) attribute names
one (:data:`CYLINDERS`, :data:`ROUND`), else a box. The chosen objects are outlined in
black, the rejected candidates of a scene with no grouping (every candidate of the
explanation) in red, the other objects faded; every end-effector target is three short axes
(x red, y green, z blue). A legend names them. A scene with a grouping has no rejected
candidates: its other objects may be chosen by another grouping, so nothing rejected them.

Each chosen or rejected object has one label: its groups, and every group it was rejected
for with what rejected it; each target has one too (its group and gripper). A label is a
plotly scene annotation, a leader line from what it names to its box. The page's size,
camera and axis ranges are fixed, so where plotly draws each label in the default view is
known here (:meth:`_View.project`, :func:`label_boxes`), and each label takes the nearest
place above, beside or below what it names where its box covers no other label and no other
label's anchor.
"""

from __future__ import annotations

import html as markup
import os
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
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

__all__ = ["CYLINDERS", "ROUND", "SIZE", "label_boxes", "plotly_js_problem", "scene_figure",
           "shape_of", "write_scene_html"]

#: Words of an object's ``shape`` attribute (else its ``instance``) drawn as a cylinder of
#: its extent (diameters x and y, height z) and as an ellipsoid of its extent.
CYLINDERS = frozenset({"cylinder", "circle", "disc", "disk", "can", "cup", "bottle", "jar",
                       "tube", "puck"})
ROUND = frozenset({"sphere", "ball", "ellipsoid", "spheroid", "orb", "apple", "orange",
                   "lemon", "lime", "peach", "plum", "tomato", "melon"})
#: The page's size (pixels, width and height): fixed, so that where plotly draws each label
#: in the default view is known when the labels are placed.
SIZE = (1200, 650)

_AXIS = 0.05  # the length (m) of a target's drawn axes
_FALLBACK = "#b0b0b0"
_SEGMENTS = 24  # around a cylinder or an ellipsoid
_MARGIN = {"l": 0, "r": 0, "t": 90, "b": 0}  # the top holds the title and the legend
_EYE = np.array([1.25, 1.25, 1.25])  # plotly's default camera, set in the layout
_FOVY = np.pi / 4  # plotly's perspective
_FONT = 11  # label font size (px)
_CHAR = 0.62  # an upper bound of a character's width, in font sizes
_LINE = 1.35  # a line's height, in font sizes
_PAD = 3  # label border and padding (px), each side
_GAP = 4  # the least space between two labels (px)
_WRAP = 56  # characters per label line
#: Page sizes tried, in multiples of :data:`SIZE`, until the labels fit (a crowded scene
#: gets a larger page, so that each label still stands clear of the others).
_GROWTH = (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0)
_CHOSEN, _OTHER, _REJECTED, _TARGETS = "chosen", "other", "rejected", "targets"
_EDGE = {_CHOSEN: "black", _REJECTED: "#c62828", _TARGETS: "#1f3a93"}
_LEGEND = {_CHOSEN: "chosen objects [their groups]", _OTHER: "other objects",
           _REJECTED: "rejected candidates (and what rejected them)",
           _TARGETS: "targets (x red, y green, z blue; group: gripper)"}
_PLOTLY_JS = "plotly.min.js"
#: The named sources of plotly's script, as plotly's ``include_plotlyjs`` takes them.
_SOURCES: dict[str, str | bool] = {"inline": True, "cdn": "cdn", "beside": _PLOTLY_JS}

# The 12 triangles of a box, over its 8 corners numbered by (x, y, z) bits.
_TRIANGLES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                       [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
_BITS = np.array([[(k >> 2) & 1, (k >> 1) & 1, k & 1] for k in range(8)], dtype=float)
_BOX_EDGES = [0, 4, 6, 2, 0, 1, 5, 7, 3, 1, -1, 4, 5, -1, 6, 7, -1, 2, 3]  # -1: a break


def _go():
    try:
        import plotly.graph_objects as go
    except ImportError:
        raise KfsemError("the 3-D view needs plotly, which is not installed; install the view "
                         "extra: pip install 'kfsem-csp[view]'") from None
    return go


# ------------------------------------------------------------------------------ solids


def shape_of(scene: Scene, i: int) -> str:
    """How object ``i`` is drawn: "cylinder", "ellipsoid" or "box".

    Its ``shape`` attribute decides when it has one (a word of :data:`CYLINDERS` or
    :data:`ROUND`, any case; any other shape is a box); without one, its ``instance``.
    """
    for attribute in ("shape", "instance"):
        value = scene.attributes.get(attribute, (None,) * scene.n_objects)[i]
        if isinstance(value, str):
            word = value.strip().lower()
            return "cylinder" if word in CYLINDERS else "ellipsoid" if word in ROUND else "box"
    return "box"


def _ring(half: np.ndarray, z: float) -> np.ndarray:
    angle = np.linspace(0.0, 2 * np.pi, _SEGMENTS, endpoint=False)
    return np.column_stack([half[0] * np.cos(angle), half[1] * np.sin(angle),
                            np.full(_SEGMENTS, z)])


def _solid(kind: str, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (in the object's frame) and triangles of a solid of half-extent ``half``."""
    n = _SEGMENTS
    if kind == "box":
        return (_BITS * 2 - 1) * half, _TRIANGLES
    if kind == "cylinder":
        vertices = np.vstack([_ring(half, -half[2]), _ring(half, half[2]),
                              [[0, 0, -half[2]], [0, 0, half[2]]]])
        k = np.arange(n)
        following = (k + 1) % n
        triangles = np.vstack([np.column_stack([k, following, n + k]),
                               np.column_stack([following, n + following, n + k]),
                               np.column_stack([np.full(n, 2 * n), following, k]),
                               np.column_stack([np.full(n, 2 * n + 1), n + k, n + following])])
        return vertices, triangles
    # An ellipsoid: rings of latitude between the two poles.
    rings = n // 2 - 1
    polar = np.linspace(0.0, np.pi, rings + 2)[1:-1]
    vertices = np.vstack([np.vstack([_ring(half * np.sin(a), 0.0) + [0, 0, -half[2] * np.cos(a)]
                                     for a in polar]),
                          [[0, 0, -half[2]], [0, 0, half[2]]]])
    k = np.arange(n)
    following = (k + 1) % n
    bands = [np.vstack([np.column_stack([r * n + k, r * n + following, (r + 1) * n + k]),
                        np.column_stack([r * n + following, (r + 1) * n + following,
                                         (r + 1) * n + k])]) for r in range(rings - 1)]
    south, north = rings * n, rings * n + 1
    caps = [np.column_stack([np.full(n, south), following, k]),
            np.column_stack([np.full(n, north), (rings - 1) * n + k,
                             (rings - 1) * n + following])]
    return vertices, np.vstack(bands + caps)


def _outline(kind: str, half: np.ndarray) -> np.ndarray:
    """Lines (NaN rows between pieces) that outline the solid, in the object's frame."""
    gap = np.full((1, 3), np.nan)
    if kind == "box":
        corners = (_BITS * 2 - 1) * half
        return np.vstack([gap if k < 0 else corners[k:k + 1] for k in _BOX_EDGES])
    if kind == "cylinder":
        rims = [np.vstack([_ring(half, z), _ring(half, z)[:1]]) for z in (-half[2], half[2])]
        sides = [np.array([[x, y, -half[2]], [x, y, half[2]]])
                 for x, y in ((half[0], 0), (-half[0], 0), (0, half[1]), (0, -half[1]))]
        pieces = rims + sides
    else:  # three principal ellipses
        ring = np.vstack([_ring(np.ones(3), 0.0), _ring(np.ones(3), 0.0)[:1]])
        pieces = [ring[:, order] * half for order in ([0, 1, 2], [0, 2, 1], [2, 0, 1])]
    return np.vstack([np.vstack([piece, gap]) for piece in pieces])[:-1]


def _placed(scene: Scene, i: int, local: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(scene.orientations[i]).apply(local) + scene.positions[i]


def _colour(scene: Scene, i: int) -> str:
    """The object's own colour when plotly knows it (a CSS name or code), else grey."""
    from _plotly_utils.basevalidators import ColorValidator  # plotly's own colour test

    name = object_colour(scene, i)
    return name if name is not None and ColorValidator.perform_validate_coerce(name) else \
        _FALLBACK


# ----------------------------------------------------------------------------- labels


def _size(lines: Sequence[str]) -> tuple[float, float]:
    """An upper bound of the box (width, height; pixels) of a label of these lines."""
    width = _CHAR * _FONT * max(len(line) for line in lines) + 2 * _PAD
    return width, _LINE * _FONT * len(lines) + 2 * _PAD


@dataclass(frozen=True)
class _Label:
    """One label: the point it names, its lines (as plotly shows text: escaped), and whom
    it is for (an object's role, or targets)."""

    anchor: np.ndarray
    lines: tuple[str, ...]
    role: str

    @property
    def size(self) -> tuple[float, float]:
        return _size(self.lines)


def _roles(scene: Scene, solution: Solution) -> tuple[dict[str, str], dict[str, list[str]]]:
    """Object id -> its role, and object id -> the lines of its label (only those with one).

    Every candidate of the explanation is drawn and labelled: groups it was rejected for
    for the same reason share one line.
    """
    groups: dict[str, list[str]] = {}
    for group, object_id in solution.assignment.items():
        groups.setdefault(object_id, []).append(group)
    reasons: dict[str, dict[str, list[str]]] = {}  # object -> reason -> groups
    if solution.explanation is not None:
        for group, candidates in solution.explanation.closest.items():
            for candidate in candidates:
                reasons.setdefault(candidate.object_id, {}).setdefault(
                    candidate.reason, []).append(group)
    roles: dict[str, str] = {}
    texts: dict[str, list[str]] = {}
    for object_id in scene.object_ids:
        if object_id in groups:
            roles[object_id] = _CHOSEN
            texts[object_id] = [f"{object_id} [{', '.join(groups[object_id])}]"]
        elif object_id in reasons:
            roles[object_id] = _REJECTED
            texts[object_id] = [f"{object_id} rejected for"]
        else:
            roles[object_id] = _OTHER
            continue
        for reason, rejected in reasons.get(object_id, {}).items():
            texts[object_id] += textwrap.wrap(f"{', '.join(rejected)}: {reason}", _WRAP,
                                              subsequent_indent="  ")
    return roles, texts


def _escaped(lines: Sequence[str]) -> tuple[str, ...]:
    """Lines as plotly shows them verbatim: an id or a value with '<' or '&' is no markup."""
    return tuple(markup.escape(line, quote=False) for line in lines)


def _labels(scene: Scene, solution: Solution, roles: dict[str, str],
            texts: dict[str, list[str]]) -> list[_Label]:
    """The objects' labels, anchored on top of them, then the targets', at their origins."""
    labels = []
    for i, object_id in enumerate(scene.object_ids):
        if object_id in texts:
            top = _placed(scene, i, (_BITS * 2 - 1) * scene.extents[i] / 2)[:, 2].max()
            labels.append(_Label(np.array([*scene.positions[i, :2], top]),
                                 _escaped(texts[object_id]), roles[object_id]))
    for target in solution.targets:
        labels.append(_Label(np.asarray(target.position, dtype=float),
                             _escaped([f"{target.group}: {target.gripper}"]), _TARGETS))
    return labels


# ------------------------------------------------------------------------- projection


@dataclass(frozen=True)
class _View:
    """The default view: axis ranges (data units) and the scene's size on the page (px)."""

    low: np.ndarray
    high: np.ndarray
    width: float
    height: float

    @property
    def aspect(self) -> np.ndarray:
        span = self.high - self.low
        return span / np.prod(span) ** (1 / 3)  # plotly's "data" aspect, stated

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels (x right, y down, from the scene's top left corner) of data points.

        plotly's camera: the axis ranges fill a box of the aspect ratio centred at 0, seen
        from ``_EYE`` towards 0 with z up, in perspective with a vertical field of view of
        45 degrees fitted to the height.
        """
        span = self.high - self.low
        model = (np.atleast_2d(points) - (self.low + self.high) / 2) / span * self.aspect
        back = _EYE / np.linalg.norm(_EYE)
        right = np.cross([0.0, 0.0, 1.0], back)
        right /= np.linalg.norm(right)
        up = np.cross(back, right)
        offset = model - _EYE
        depth = -(offset @ back)
        scale = self.height / 2 / np.tan(_FOVY / 2)
        return np.column_stack([self.width / 2 + scale * (offset @ right) / depth,
                                self.height / 2 - scale * (offset @ up) / depth])


def _box(centre: np.ndarray, size: tuple[float, float]) -> np.ndarray:
    return np.array([centre[0] - size[0] / 2, centre[1] - size[1] / 2,
                     centre[0] + size[0] / 2, centre[1] + size[1] / 2])


def _place(anchors: np.ndarray, sizes: Sequence[tuple[float, float]], width: float,
           height: float) -> list[np.ndarray] | None:
    """A centre (pixels) per label, nearest its anchor, such that no two label boxes overlap,
    none covers an anchor and all lie inside the scene's ``width`` x ``height`` pixels;
    None when some label finds no such place.

    Places are tried on a grid of half a line by one character; above the anchor (the box's
    lower edge a line above it) counts nearer than beside or below it.
    """
    dx, dy = np.meshgrid(np.arange(-width, width + 1, _FONT),
                         np.arange(-height, height + 1, _FONT / 2))
    dx, dy = dx.ravel(), dy.ravel()
    cost = np.hypot(dx, np.where(dy <= 0, dy, 3 * dy))
    taken = [_box(anchor, (2 * _GAP, 2 * _GAP)) for anchor in anchors]
    centres = []
    for anchor, (w, h) in zip(anchors, sizes):
        x, y = anchor[0] + dx, anchor[1] + dy - (h / 2 + _FONT)
        free = (x - w / 2 >= 0) & (y - h / 2 >= 0) & (x + w / 2 <= width) & (y + h / 2 <= height)
        for other in taken:  # boxes closer than _GAP overlap
            free &= ((x + w / 2 + _GAP <= other[0]) | (other[2] + _GAP <= x - w / 2)
                     | (y + h / 2 + _GAP <= other[1]) | (other[3] + _GAP <= y - h / 2))
        if not free.any():
            return None
        best = int(np.argmin(np.where(free, cost, np.inf)))
        centres.append(np.array([x[best], y[best]]))
        taken.append(_box(centres[-1], (w, h)))
    return centres


def _bounds(scene: Scene, solution: Solution) -> tuple[np.ndarray, np.ndarray]:
    """Axis ranges that hold every object and every target's axes, with a margin."""
    points = [_placed(scene, i, (_BITS * 2 - 1) * scene.extents[i] / 2)
              for i in range(scene.n_objects)]
    points += [np.asarray(t.position, dtype=float)[None] + _AXIS * side
               for t in solution.targets for side in (-1.0, 1.0)]
    every = np.vstack(points)
    low, high = every.min(axis=0), every.max(axis=0)
    pad = max(0.05 * float((high - low).max()), 0.02)
    return low - pad, high + pad


def _fit(labels: Sequence[_Label], low: np.ndarray,
         high: np.ndarray) -> tuple[_View, np.ndarray, list[np.ndarray]]:
    """The smallest page of :data:`_GROWTH` on which every label has a place: its view,
    the labels' anchors and centres (pixels)."""
    for growth in _GROWTH:
        view = _View(low, high, growth * SIZE[0] - _MARGIN["l"] - _MARGIN["r"],
                     growth * SIZE[1] - _MARGIN["t"] - _MARGIN["b"])
        anchors = view.project(np.array([label.anchor for label in labels]).reshape(-1, 3))
        centres = _place(anchors, [label.size for label in labels], view.width, view.height)
        if centres is not None:
            return view, anchors, centres
    raise KfsemError(f"the 3-D view has no room for {len(labels)} labels that do not cover "
                     f"one another, even on a page {_GROWTH[-1]:g} times the usual size; "
                     "show a scene with fewer objects to label")


def _view(figure) -> _View:
    layout = figure.layout
    ranges = [layout.scene[axis].range for axis in ("xaxis", "yaxis", "zaxis")]
    return _View(np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges]),
                 layout.width - layout.margin.l - layout.margin.r,
                 layout.height - layout.margin.t - layout.margin.b)


def label_boxes(figure) -> list[tuple[str, np.ndarray]]:
    """Each label of a :func:`scene_figure` and the box that bounds it in the default view:
    (left, top, right, bottom), pixels from the scene's top left corner.

    The page is of a fixed size with a fixed camera and fixed axis ranges, so where plotly
    draws a label follows from the figure alone: its anchor projected, moved by its
    ``ax``, ``ay`` offset.
    """
    view = _view(figure)
    boxes = []
    for note in figure.layout.scene.annotations:
        head = view.project(np.array([note.x, note.y, note.z]))[0]
        boxes.append((note.text, _box(head + [note.ax, note.ay], _size(note.text.split("<br>")))))
    return boxes


# ----------------------------------------------------------------------------- figure


def _axes(go, target: Target) -> list:
    turn = Rotation.from_quat(target.orientation)
    origin = np.asarray(target.position)
    traces = []
    for axis, colour in zip(np.eye(3), ("red", "green", "blue")):
        end = origin + turn.apply(axis) * _AXIS
        traces.append(go.Scatter3d(x=[origin[0], end[0]], y=[origin[1], end[1]],
                                   z=[origin[2], end[2]], mode="lines", showlegend=False,
                                   legendgroup=_TARGETS, line={"color": colour, "width": 6},
                                   hoverinfo="skip"))
    return traces


def _legend(go, role: str):
    """A legend entry for a role: a trace with no points, in the role's style."""
    style: dict = ({"mode": "markers", "marker": {"symbol": "square", "size": 8,
                                                   "color": _FALLBACK, "opacity": 0.5}}
                   if role == _OTHER else
                   {"mode": "lines+markers", "line": {"color": _EDGE[role], "width": 4},
                    "marker": {"symbol": "diamond", "size": 4, "color": _EDGE[role]}}
                   if role == _TARGETS else
                   {"mode": "lines", "line": {"color": _EDGE[role], "width": 4}})
    return go.Scatter3d(x=[None], y=[None], z=[None], name=_LEGEND[role], legendgroup=role,
                        showlegend=True, hoverinfo="skip", **style)


def _hover(scene: Scene, i: int) -> str:
    values = [f"{name}: {values[i]}" for name, values in scene.attributes.items()
              if values[i] is not None]
    return "<br>".join(_escaped([scene.object_ids[i], *values]))


def scene_figure(model: TaskModel, scene: Scene, solution: Solution | None = None):
    """The plotly figure of ``scene``, solved with ``model`` (or with ``solution``)."""
    go = _go()
    if solution is None:
        from .reproduce.solving import solve  # the solver loads only when a scene is shown
        solution = solve(model, scene)
    roles, texts = _roles(scene, solution)
    traces: list = []
    for i, object_id in enumerate(scene.object_ids):
        kind, half, role = shape_of(scene, i), scene.extents[i] / 2, roles[object_id]
        vertices, triangles = _solid(kind, half)
        # Single precision and 16-bit indices: the page carries a quarter of the bytes.
        vertices = _placed(scene, i, vertices).astype(np.float32)
        triangles = triangles.astype(np.uint16)
        traces.append(go.Mesh3d(
            x=vertices[:, 0], y=vertices[:, 1], z=vertices[:, 2], i=triangles[:, 0],
            j=triangles[:, 1], k=triangles[:, 2], color=_colour(scene, i),
            opacity={_CHOSEN: 0.9, _REJECTED: 0.7, _OTHER: 0.35}[role], name=object_id,
            legendgroup=role, showlegend=False, hovertext=_hover(scene, i), hoverinfo="text"))
        if role != _OTHER:
            edge = _placed(scene, i, _outline(kind, half)).astype(np.float32)
            traces.append(go.Scatter3d(x=edge[:, 0], y=edge[:, 1], z=edge[:, 2], mode="lines",
                                       line={"color": _EDGE[role], "width": 3},
                                       legendgroup=role, showlegend=False, hoverinfo="skip"))
    for target in solution.targets:
        traces.extend(_axes(go, target))
    present = {roles[o] for o in scene.object_ids} | ({_TARGETS} if solution.targets else set())
    traces.extend(_legend(go, role) for role in _LEGEND if role in present)
    status = ("a grouping" if solution.feasible else
              "no grouping: the closest candidates and why" if solution.explanation else
              solution.status.value)
    labels = _labels(scene, solution, roles, texts)
    view, anchors, centres = _fit(labels, *_bounds(scene, solution))
    annotations = [{"x": label.anchor[0], "y": label.anchor[1], "z": label.anchor[2],
                    "ax": centre[0] - anchor[0], "ay": centre[1] - anchor[1],
                    "text": "<br>".join(label.lines), "showarrow": True, "arrowhead": 0,
                    "arrowwidth": 1, "arrowcolor": "#555555", "xanchor": "center",
                    "yanchor": "middle", "align": "left",
                    "font": {"size": _FONT, "color": _EDGE[label.role]},
                    "bgcolor": "rgba(255, 255, 255, 0.85)", "bordercolor": _EDGE[label.role],
                    "borderwidth": 1, "borderpad": 2}
                   for label, anchor, centre in zip(labels, anchors, centres)]
    figure = go.Figure(traces)
    figure.update_layout(
        title={"text": f"{Path(scene.source).name if scene.source else 'scene'}: {status}",
               "x": 0.01, "y": 0.98, "yanchor": "top"},
        legend={"orientation": "h", "x": 0.0, "y": 1.0, "yanchor": "bottom"},
        scene={"xaxis": {"title": {"text": f"x (m, {scene.frame})"},
                         "range": [view.low[0], view.high[0]]},
               "yaxis": {"title": {"text": "y (m)"}, "range": [view.low[1], view.high[1]]},
               "zaxis": {"title": {"text": "z (m)"}, "range": [view.low[2], view.high[2]]},
               "aspectmode": "manual", "aspectratio": dict(zip("xyz", view.aspect)),
               "camera": {"eye": dict(zip("xyz", _EYE)), "center": {"x": 0, "y": 0, "z": 0},
                          "up": {"x": 0, "y": 0, "z": 1},
                          "projection": {"type": "perspective"}},
               "annotations": annotations},
        width=view.width + _MARGIN["l"] + _MARGIN["r"],
        height=view.height + _MARGIN["t"] + _MARGIN["b"], autosize=False, margin=_MARGIN)
    return figure


# ------------------------------------------------------------------------------- HTML


def plotly_js_problem(plotly_js: str | Path) -> str | None:
    """Why ``plotly_js`` names no source of plotly's script (None: it does)."""
    if plotly_js in _SOURCES:
        return None
    copy = Path(plotly_js)
    if copy.suffix.lower() != ".js" or not copy.is_file():
        return (f"'{plotly_js}' is not a .js file; give inline (the default), cdn, beside "
                "(write plotly.min.js beside the HTML file) or the path of a local copy of "
                "plotly.min.js")
    return None


def _write_beside(copy: Path) -> None:
    """Write plotly's script to ``copy``, unless it holds it already; never over another."""
    from plotly.offline import get_plotlyjs

    script = get_plotlyjs().encode("utf-8")
    if copy.exists() and copy.read_bytes() != script:
        raise KfsemError(f"'{copy}' already exists and is not this plotly's script, so it is "
                         "left as it is; remove it, or give its path to load it as it is")
    if not copy.exists():
        write_bytes_atomically(copy, script)


def _script(plotly_js: str | Path, output: Path) -> str | bool:
    """What plotly's ``include_plotlyjs`` takes for ``plotly_js``, writing plotly.min.js
    beside ``output`` for "beside"."""
    if plotly_js == "beside":
        _write_beside(output.parent / _PLOTLY_JS)
    if plotly_js in _SOURCES:
        return _SOURCES[str(plotly_js)]
    copy = Path(plotly_js).resolve()
    try:
        return Path(os.path.relpath(copy, output.resolve().parent)).as_posix()
    except ValueError:  # on another drive: only an absolute address reaches it
        return copy.as_uri()


def write_scene_html(model: TaskModel, scene: Scene, output: str | Path, *,
                     solution: Solution | None = None, grouping: int | None = None,
                     plotly_js: str | Path = "inline") -> None:
    """Write the 3-D view to one HTML file (written whole, never half).

    The scene is shown with ``solution``, or solved with ``model``: its ``grouping``-th
    grouping in the documented order (default: the first, as ``solve`` gives it).

    ``plotly_js``: where the page loads plotly's script from. "inline" (the default): the
    file holds it (about 5 MB) and opens offline; "cdn": plotly's CDN (a few kB, needs the
    network); "beside": a copy written as plotly.min.js next to the file (an existing file
    of that name is used when it holds the same script, else refused); else the path of a
    local copy of plotly.min.js, referenced relative to the file.
    """
    output = Path(output)
    if output.suffix.lower() not in (".html", ".htm"):
        raise KfsemError(f"cannot write the 3-D view to '{output}': give a file name ending "
                         "in .html")
    if solution is not None and grouping is not None:
        raise KfsemError("give a solution or a grouping number to show, not both")
    if grouping is not None:
        solution = nth_grouping(model, scene, grouping)
    problem = plotly_js_problem(plotly_js)
    if problem is not None:
        raise KfsemError(f"plotly_js: {problem}")
    figure = scene_figure(model, scene, solution)
    script = _script(plotly_js, output)
    body = figure.to_html(include_plotlyjs=script, full_html=False)
    title = markup.escape(Path(scene.source).name if scene.source else "scene")
    html = ("<!DOCTYPE html>\n<html>\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{title}: kfsem 3-D view</title>\n"
            "<style>body { margin: 0; }</style>\n</head>\n"
            f"<body>\n{body}\n</body>\n</html>\n")
    write_bytes_atomically(output, html.encode("utf-8"))
