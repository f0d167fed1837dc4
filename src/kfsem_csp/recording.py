"""Recordings to watch learning and reproduction in a robotics viewer (``kfsem show -o
FILE.mcap``).

One MCAP file of ROS 2 messages (written with rosbags, the ``ros`` extra), which Foxglove
opens and ``ros2 bag play`` replays into RViz. Time is the story: each demonstration's
keyframes one after another, one second apart (``STEP_NS``), from ``START_NS``; then, given
a scene, the scene with the candidates of each group, its grouping (or why it has none), and
the end effector at each target in turn. Every instant's ``visualization_msgs/MarkerArray``
on ``/kfsem/markers`` starts with a DELETEALL, so the view at a time is the state at that
time, whichever way the timeline is scrubbed. Its marker namespaces:

``objects``, ``labels``
    every object as a CUBE, CYLINDER or SPHERE (by its ``shape`` attribute, else its
    ``instance``, as the 3-D view draws it: :func:`~kfsem_csp.view3d.shape_of`) in its own
    ``color``, and its id, attribute values and groups as text;
``end_effector``
    the end effector's axes (x red, y green, z blue) and a sphere, green when the gripper is
    open, red when closed;
``keyframe``
    what the keyframe is: ``kept as c2: grasp, reference O2`` or ``dropped: ...`` (why,
    from learning's reduction);
``reference``
    the reference object of a kept keyframe, outlined in yellow;
``learned``
    the model's pose of the keyframe's group composed with its reference object's pose in
    this demonstration (axes and a label with its distance from the demonstrated pose);
``candidates``, ``chosen``, ``targets``, ``rejected``, ``explanation``
    the scene's candidates of each group, the chosen grouping, the targets (axes and the
    gripper command), or the closest candidates with what rejected them and the
    explanation.

``/tf`` (``tf2_msgs/TFMessage``) holds the same poses as frames: ``d1/O2``,
``d1/end_effector``, ``d1/learned/c2`` for demonstration 1, ``scene/O2`` and
``scene/target/c2`` for the scene; ``/kfsem/keyframe`` (``std_msgs/String``) says what each
instant is, and ``/kfsem/explanation`` why a scene has no grouping. All poses are in the
model's (the scene's) frame.

The content is built as plain records (:func:`recording`), then written
(:func:`write_recording`): the first never needs rosbags, the second loads it.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import InputFormatError, KfsemError
from .geometry import compose_pose_floats
from .io.outputs import write_bytes_atomically
from .learn.reduction import fumbles, reduce_demonstration
from .model.task_model import TaskModel
from .plot import object_colour
from .records import DemonstrationSet, Scene, keyframe_scene
from .results import Explanation, Solution, group_role, object_line
from .view3d import shape_of

if TYPE_CHECKING:
    from .reproduce.session import Reproduction

__all__ = ["Instant", "KeyframeRole", "Mark", "keyframe_roles", "recording", "write_recording",
           "MARKERS_TOPIC", "TF_TOPIC", "KEYFRAME_TOPIC", "EXPLANATION_TOPIC", "START_NS",
           "STEP_NS"]

MARKERS_TOPIC = "/kfsem/markers"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
TF_TOPIC = "/tf"
KEYFRAME_TOPIC = "/kfsem/keyframe"
EXPLANATION_TOPIC = "/kfsem/explanation"
#: The recording's first instant (ns since the epoch), and the time between two instants.
START_NS = 0
STEP_NS = 1_000_000_000

_AXIS = 0.05  # the length (m) of drawn axes
_TEXT = 0.012  # the height (m) of label text
_Vector = tuple[float, float, float]
_Quaternion = tuple[float, float, float, float]
_Colour = tuple[float, float, float, float]  # r, g, b, a in [0, 1]

#: Marker kinds, as visualization_msgs/Marker numbers them.
MARKER_TYPES = {"arrow": 0, "cube": 1, "sphere": 2, "cylinder": 3, "lines": 5, "text": 9}
#: The solid the 3-D view draws an object as (:func:`~kfsem_csp.view3d.shape_of`) -> its marker.
_MARKER_OF_SHAPE = {"box": "cube", "cylinder": "cylinder", "ellipsoid": "sphere"}
#: CSS colour names (as :func:`~kfsem_csp.plot.object_colour` gives them) -> RGB.
_RGB = {"red": (0.86, 0.1, 0.1), "green": (0.1, 0.6, 0.2), "blue": (0.1, 0.3, 0.85),
        "yellow": (0.95, 0.85, 0.1), "orange": (1.0, 0.55, 0.0), "purple": (0.5, 0.2, 0.6),
        "white": (0.95, 0.95, 0.95), "black": (0.1, 0.1, 0.1), "grey": (0.5, 0.5, 0.5),
        "gray": (0.5, 0.5, 0.5), "brown": (0.55, 0.35, 0.15), "pink": (1.0, 0.6, 0.7),
        "cyan": (0.0, 0.8, 0.8), "magenta": (0.8, 0.0, 0.8)}
_FALLBACK = (0.69, 0.69, 0.69)
_AXES_COLOURS = ((1.0, 0.0, 0.0, 1.0), (0.0, 0.8, 0.0, 1.0), (0.0, 0.3, 1.0, 1.0))
_HIGHLIGHT = {"reference": (1.0, 0.9, 0.0, 0.35), "candidates": (0.3, 0.7, 1.0, 0.3),
              "chosen": (1.0, 0.9, 0.0, 0.35), "rejected": (1.0, 0.1, 0.1, 0.35)}
_IDENTITY: _Quaternion = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Mark:
    """One marker: ``kind`` a key of :data:`MARKER_TYPES`; ``points`` (and their
    ``colours``) for lines and arrows; ``text`` for text."""

    ns: str
    id: int
    kind: str
    position: _Vector
    orientation: _Quaternion = _IDENTITY
    scale: _Vector = (1.0, 1.0, 1.0)
    colour: _Colour = (1.0, 1.0, 1.0, 1.0)
    text: str = ""
    points: tuple[_Vector, ...] = ()
    colours: tuple[_Colour, ...] = ()


@dataclass(frozen=True)
class Instant:
    """What the recording shows at one time: its markers, its /tf frames (child frame ->
    pose), what it is (``title``), and for a scene with no grouping the explanation."""

    time_ns: int
    frame: str
    title: str
    marks: tuple[Mark, ...] = ()
    frames: tuple[tuple[str, _Vector, _Quaternion], ...] = ()
    explanation: tuple[str, ...] = ()


@dataclass(frozen=True)
class KeyframeRole:
    """What learning made of one keyframe: kept in ``group`` (with its ``reference``
    object, None for the base frame) or dropped (``group`` None); ``why`` in words."""

    keyframe: int  # 0-based
    group: str | None
    action: str | None
    reference: str | None
    why: str

    @property
    def kept(self) -> bool:
        return self.group is not None


# ------------------------------------------------------------------ what learning kept


def _check_same_demonstrations(model: TaskModel, demonstrations: DemonstrationSet) -> None:
    if not isinstance(demonstrations, DemonstrationSet):
        raise KfsemError(f"expected a DemonstrationSet, got {type(demonstrations).__name__}; "
                         "read a file with kfsem_csp.load_demonstrations(path) first")
    learned = {d["name"]: d["keyframes"] for d in model.records[0].get("demonstrations", ())}
    given = {d.name: d.n_keyframes for d in demonstrations.demonstrations}
    where = f" in '{demonstrations.source}'" if demonstrations.source else ""
    fix = "Give the demonstrations file the model was learned from"
    if list(given) != list(learned):
        raise InputFormatError(
            f"the demonstrations{where} are not those the model was learned from: the model "
            f"names {len(learned)} ({', '.join(map(repr, learned))}), these are {len(given)} "
            f"({', '.join(map(repr, given))}). {fix}")
    for name, count in given.items():
        if count != learned[name]:
            raise InputFormatError(
                f"demonstration '{name}'{where} has {count} keyframes, the one the model was "
                f"learned from had {learned[name]}. {fix}")


def _kept_by_model(model: TaskModel, index: int) -> dict[int, KeyframeRole]:
    """Keyframe (0-based) -> its role, as the model's evidence records it."""
    kept = {0: KeyframeRole(0, model.groups[0], "initial", None,
                            "kept as c1: the scene before the demonstration")}
    for name in model.keyframe_groups:
        group = model.group(name)
        evidence = group.evidence
        keyframe = int(evidence["keyframes"][index]) - 1
        reference = evidence["objects"][index] if group.frame == "object" else None
        where = f"reference {reference}" if reference is not None else "the base frame"
        kept[keyframe] = KeyframeRole(keyframe, name, group.action, reference,
                                      f"kept as {name}: {group.action}, {where}")
    return kept


def keyframe_roles(model: TaskModel, demonstrations: DemonstrationSet
                   ) -> tuple[tuple[KeyframeRole, ...], ...]:
    """Per demonstration, every keyframe's role: kept (the model's evidence: group and
    reference object) or dropped, and why (learning's reduction with the model's settings).

    Raises
    ------
    InputFormatError
        When ``demonstrations`` are not those the model was learned from.
    """
    _check_same_demonstrations(model, demonstrations)
    config = model.config
    keep_all = dataclasses.replace(config, regrasp=False)
    roles = []
    for index, demo in enumerate(demonstrations.demonstrations):
        kept = _kept_by_model(model, index)
        fumbled = {k.keyframe: k for pair in fumbles(reduce_demonstration(demo, index, keep_all))
                   for k in pair}
        reduced = {k.keyframe for k in reduce_demonstration(demo, index, config)}
        if reduced != set(kept):
            raise InputFormatError(
                f"demonstration '{demo.name}': learning with the model's settings keeps "
                f"keyframes {sorted(k + 1 for k in reduced)}, the model records "
                f"{sorted(k + 1 for k in kept)}; the demonstrations are not those the model "
                "was learned from. Give the demonstrations file the model was learned from")
        row = []
        for k in range(demo.n_keyframes):
            if k in kept:
                row.append(kept[k])
            elif k in fumbled:
                row.append(KeyframeRole(k, None, None, None, (
                    f"dropped: {fumbled[k].actor} was put down and picked up again at once "
                    "(a fumbled grasp)")))
            else:
                row.append(KeyframeRole(k, None, None, None, (
                    "dropped: nothing was grasped, released or changed since the keyframe "
                    "before")))
        roles.append(tuple(row))
    return tuple(roles)


# ------------------------------------------------------------------------------ marks


def _rgb(scene: Scene, i: int) -> tuple[float, float, float]:
    name = object_colour(scene, i)
    if name is not None and name.startswith("#") and len(name) == 7:
        return (int(name[1:3], 16) / 255, int(name[3:5], 16) / 255, int(name[5:7], 16) / 255)
    return _RGB.get(name or "", _FALLBACK)


def _shape(scene: Scene, i: int) -> str:
    """The marker of object ``i``: the solid the 3-D view draws it as, by one rule."""
    return _MARKER_OF_SHAPE[shape_of(scene, i)]


def _pose_of(scene: Scene, i: int) -> tuple[_Vector, _Quaternion]:
    return _vector(scene.positions[i]), _quaternion(scene.orientations[i])


def _object_marks(model: TaskModel, scene: Scene, notes: Sequence[str]) -> list[Mark]:
    """Every object in its shape and colour, and its label (id, values, ``notes[i]``)."""
    marks = []
    for i, object_id in enumerate(scene.object_ids):
        position, orientation = _pose_of(scene, i)
        x, y, z = (float(v) for v in scene.extents[i])
        marks.append(Mark("objects", i, _shape(scene, i), position, orientation, (x, y, z),
                          (*_rgb(scene, i), 0.85)))
        text = object_line(model, scene, object_id) + (f"\n{notes[i]}" if notes[i] else "")
        marks.append(Mark("labels", i, "text", (position[0], position[1],
                                                position[2] + z / 2 + 2.5 * _TEXT),
                          scale=(_TEXT, _TEXT, _TEXT), text=text))
    return marks


def _highlight(scene: Scene, i: int, ns: str) -> Mark:
    """Object i outlined: its shape a little larger, translucent."""
    position, orientation = _pose_of(scene, i)
    x, y, z = (float(v) * 1.25 + 0.01 for v in scene.extents[i])
    return Mark(ns, i, _shape(scene, i), position, orientation, (x, y, z), _HIGHLIGHT[ns])


def _axes(ns: str, ident: int, position: _Vector, orientation: _Quaternion) -> Mark:
    """Three short lines along the pose's x, y and z axes (red, green, blue)."""
    points: list[_Vector] = []
    for axis in ((_AXIS, 0.0, 0.0), (0.0, _AXIS, 0.0), (0.0, 0.0, _AXIS)):
        end, _ = compose_pose_floats(position, orientation, axis, _IDENTITY)
        points += [position, end]
    colours = tuple(c for colour in _AXES_COLOURS for c in (colour, colour))
    return Mark(ns, ident, "lines", (0.0, 0.0, 0.0), scale=(0.004, 0.0, 0.0),
                points=tuple(points), colours=colours)


def _text(ns: str, ident: int, position: _Vector, text: str, colour: _Colour,
          above: float = 0.03) -> Mark:
    return Mark(ns, ident, "text", (position[0], position[1], position[2] + above),
                scale=(_TEXT, _TEXT, _TEXT), colour=colour, text=text)


def _end_effector(position: _Vector, orientation: _Quaternion, closed: bool) -> list[Mark]:
    grip = (0.85, 0.1, 0.1, 0.9) if closed else (0.1, 0.75, 0.2, 0.9)
    return [_axes("end_effector", 0, position, orientation),
            Mark("end_effector", 1, "sphere", position, scale=(0.015, 0.015, 0.015),
                 colour=grip)]


def _vector(values: Any) -> _Vector:
    x, y, z = (float(v) for v in values)
    return (x, y, z)


def _quaternion(values: Any) -> _Quaternion:
    qx, qy, qz, qw = (float(v) for v in values)
    return (qx, qy, qz, qw)


# ------------------------------------------------------------------------ demonstrations


def _selected_in(model: TaskModel, index: int) -> dict[str, list[str]]:
    """Object id -> the object groups that took it in demonstration ``index``, with their
    roles (``c2: grasp``, ``c4: on c2``)."""
    taken: dict[str, list[str]] = {}
    for name in model.object_groups:
        taken.setdefault(model.group(name).evidence["objects"][index], []).append(
            f"{name}: {group_role(model, name)}")
    return taken


def _learned_marks(model: TaskModel, scene: Scene, role: KeyframeRole, prefix: str,
                   hand: tuple[_Vector, _Quaternion]
                   ) -> tuple[list[Mark], list[tuple[str, _Vector, _Quaternion]]]:
    """The learned pose of a kept keyframe's group, on its reference object here."""
    assert role.group is not None
    pose = model.group(role.group).pose
    if pose is None:  # c1, the initial scene: no robot pose
        return [], []
    if role.reference is None:
        position, orientation = pose.position, pose.orientation
    else:
        at, turn = _pose_of(scene, scene.index_of(role.reference))
        position, orientation = compose_pose_floats(at, turn, pose.position, pose.orientation)
    offset = math.dist(position, hand[0])
    dot = abs(sum(a * b for a, b in zip(orientation, hand[1])))
    angle = math.degrees(2 * math.acos(min(1.0, dot)))
    words = (f"{role.group} learned: {offset * 1000:.1f} mm, {angle:.1f} deg from the "
             "demonstrated pose")
    marks = [_axes("learned", 0, position, orientation),
             _text("learned", 1, position, words, (1.0, 0.85, 0.2, 1.0), above=-0.03),
             Mark("learned", 2, "arrow", (0.0, 0.0, 0.0), scale=(0.002, 0.005, 0.008),
                  colour=(1.0, 0.85, 0.2, 1.0), points=(hand[0], position))]
    return marks, [(f"{prefix}/learned/{role.group}", position, orientation)]


def _demonstration_instants(model: TaskModel, demonstrations: DemonstrationSet,
                            start: int) -> list[Instant]:
    instants: list[Instant] = []
    for index, (demo, roles) in enumerate(zip(demonstrations.demonstrations,
                                              keyframe_roles(model, demonstrations))):
        prefix = f"d{index + 1}"
        taken = _selected_in(model, index)
        for role in roles:
            k = role.keyframe
            scene = keyframe_scene(demonstrations, index, k)
            notes = [", ".join(taken.get(o, ())) for o in scene.object_ids]
            hand = (_vector(demo.ee_positions[k]), _quaternion(demo.ee_orientations[k]))
            closed = bool(demo.gripper_closed[k])
            title = (f"demonstration '{demo.name}', keyframe {k + 1} of {demo.n_keyframes} "
                     f"(gripper {'closed' if closed else 'open'}): {role.why}")
            marks = _object_marks(model, scene, notes) + _end_effector(*hand, closed)
            marks.append(_text("keyframe", 0, hand[0], title,
                               (0.2, 1.0, 0.3, 1.0) if role.kept else (0.7, 0.7, 0.7, 1.0),
                               above=0.06))
            frames = [(f"{prefix}/{o}", *_pose_of(scene, i))
                      for i, o in enumerate(scene.object_ids)]
            frames.append((f"{prefix}/end_effector", *hand))
            if role.kept:
                if role.reference is not None:
                    marks.append(_highlight(scene, scene.index_of(role.reference), "reference"))
                learned, learned_frames = _learned_marks(model, scene, role, prefix, hand)
                marks += learned
                frames += learned_frames
            instants.append(Instant(start + len(instants) * STEP_NS, demonstrations.frame,
                                    title, tuple(marks), tuple(frames)))
    return instants


# -------------------------------------------------------------------------------- scene


def _candidates(session: Reproduction) -> dict[str, list[str]]:
    """Object id -> the groups whose own (unary) constraints it meets, by the solver's masks."""
    masks, scene = session.masks(), session.scene
    of: dict[str, list[str]] = {}
    for name in session.model.object_groups:
        meets = np.ones(scene.n_objects, dtype=bool)
        for domain in session.model.group(name).domains:
            meets &= masks.unary(domain)
        for i in np.flatnonzero(meets):
            of.setdefault(scene.object_ids[int(i)], []).append(name)
    return of


def _scene_instants(session: Reproduction, solution: Solution, start: int) -> list[Instant]:
    model, scene = session.model, session.scene
    of = _candidates(session)
    name = Path(scene.source).name if scene.source else "the scene"
    objects = [(f"scene/{o}", *_pose_of(scene, i)) for i, o in enumerate(scene.object_ids)]
    notes = [f"candidate of {', '.join(of[o])}" if o in of else "" for o in scene.object_ids]
    first = Instant(start, scene.frame, f"{name}: the candidates of each group (objects "
                    "meeting its own constraints)",
                    tuple(_object_marks(model, scene, notes)
                          + [_highlight(scene, scene.index_of(o), "candidates") for o in of]),
                    tuple(objects))
    if not solution.feasible:
        explanation = solution.explanation or session.explain()  # a solution given without
        return [first, _no_grouping(model, scene, explanation, start + STEP_NS, name, objects)]
    chosen: dict[str, list[str]] = {}
    for group, object_id in solution.assignment.items():
        chosen.setdefault(object_id, []).append(f"{group}: {group_role(model, group)}")
    notes = [", ".join(chosen.get(o, ())) for o in scene.object_ids]
    marks = _object_marks(model, scene, notes)
    marks += [_highlight(scene, scene.index_of(o), "chosen") for o in chosen]
    frames = list(objects)
    for k, target in enumerate(solution.targets):  # the gripper state there: open / closed
        marks.append(_axes("targets", 2 * k, target.position, target.orientation))
        marks.append(_text("targets", 2 * k + 1, target.position,
                           f"{target.group}: {target.gripper}", (1.0, 1.0, 1.0, 1.0)))
        frames.append((f"scene/target/{target.group}", target.position, target.orientation))
    grouping = ", ".join(f"{g} = {o}" for g, o in solution.assignment.items())
    instants = [first, Instant(start + STEP_NS, scene.frame, f"{name}: the grouping "
                               f"{grouping}", tuple(marks), tuple(frames))]
    for target in solution.targets:
        hand = _end_effector(target.position, target.orientation, target.gripper == "closed")
        instants.append(Instant(start + len(instants) * STEP_NS, scene.frame,
                                f"{name}: target {target.group}: {target.gripper}",
                                tuple(marks + hand), tuple(frames)))
    return instants


def _no_grouping(model: TaskModel, scene: Scene, explanation: Explanation, time: int,
                 name: str, objects: list[tuple[str, _Vector, _Quaternion]]) -> Instant:
    rejected: dict[str, list[str]] = {}
    for group, found in explanation.closest.items():
        for candidate in found:
            rejected.setdefault(candidate.object_id, []).append(
                f"{group}? rejected because {candidate.reason}")
    notes = ["\n".join(rejected.get(o, ())) for o in scene.object_ids]
    marks = _object_marks(model, scene, notes)
    marks += [_highlight(scene, scene.index_of(o), "rejected") for o in rejected]
    lines = tuple(explanation.lines())
    top = (float(scene.positions[:, 0].mean()), float(scene.positions[:, 1].mean()),
           float((scene.positions[:, 2] + scene.extents[:, 2] / 2).max()))
    marks.append(_text("explanation", 0, top, "\n".join(lines), (1.0, 0.4, 0.4, 1.0),
                       above=0.12))
    return Instant(time, scene.frame, f"{name}: no grouping", tuple(marks), tuple(objects),
                   lines)


# ------------------------------------------------------------------------- the recording


def recording(model: TaskModel, *, demonstrations: DemonstrationSet | None = None,
              scene: Scene | None = None, solution: Solution | None = None
              ) -> tuple[Instant, ...]:
    """What :func:`write_recording` writes, instant by instant, from ``START_NS``.

    ``demonstrations``: those the model was learned from, each keyframe one instant.
    ``scene``: then the scene, solved with ``model`` (or shown with ``solution``).
    """
    if demonstrations is None and scene is None:
        raise KfsemError("a recording shows demonstrations, a scene or both; give "
                         "demonstrations=, scene= or both")
    if solution is not None and scene is None:
        raise KfsemError("a solution is shown in its scene; give scene= with it")
    instants: list[Instant] = ([] if demonstrations is None else
                               _demonstration_instants(model, demonstrations, START_NS))
    if scene is not None:
        from .reproduce.session import Reproduction  # the solver loads only for a scene
        session = Reproduction(model, scene)
        instants += _scene_instants(session, session.solve() if solution is None else solution,
                                    START_NS + len(instants) * STEP_NS)
    return tuple(instants)


def write_recording(model: TaskModel, output: str | Path, *,
                    demonstrations: DemonstrationSet | None = None, scene: Scene | None = None,
                    solution: Solution | None = None, grouping: int | None = None) -> None:
    """Write :func:`recording` to one MCAP file of ROS 2 messages (written whole, never half).

    ``grouping``: show the scene's N-th grouping in the documented order (default: the
    first, as ``solve`` gives it). Needs the ``ros`` extra (rosbags).
    """
    if Path(output).suffix.lower() != ".mcap":
        raise KfsemError(f"cannot write a recording to '{output}': give a file name ending in "
                         ".mcap")
    if grouping is not None:
        if scene is None or solution is not None:
            raise KfsemError("a grouping number picks a grouping of the scene: give scene= "
                             "and no solution= with it")
        from .plot import _solution as nth_grouping  # the N-th grouping, as draw() finds it
        solution = nth_grouping(model, scene, grouping)
    from .io.bag_reading import rosbags_package

    rosbags = rosbags_package()  # before any work: the error says how to install it
    instants = recording(model, demonstrations=demonstrations, scene=scene, solution=solution)
    target = Path(os.path.realpath(output))
    try:  # rosbags writes a bag folder: built hidden beside the output, as every output is
        staging = tempfile.TemporaryDirectory(prefix=f".{target.name}.", suffix=".tmp",
                                              dir=target.parent)
    except OSError as error:
        raise KfsemError(f"cannot write '{output}': {error.strerror or error}") from None
    with staging as folder:
        write_bytes_atomically(output, _mcap_bytes(rosbags, instants, Path(folder) / "bag"))


# --------------------------------------------------------------------------- writing


def _mcap_bytes(rosbags: Any, instants: Sequence[Instant], bag: Path) -> bytes:
    """The instants as a ROS 2 MCAP file, written by rosbags as the bag folder ``bag``."""
    from .io.bag_reading import STRING, TF_TYPE

    store = rosbags.typesys.get_typestore(rosbags.typesys.Stores.ROS2_HUMBLE)
    with rosbags.rosbag2.Writer(bag, version=9,
                                storage_plugin=rosbags.rosbag2.StoragePlugin.MCAP) as writer:
        markers = writer.add_connection(MARKERS_TOPIC, MARKER_ARRAY, typestore=store)
        frames = writer.add_connection(TF_TOPIC, TF_TYPE, typestore=store)
        titles = writer.add_connection(KEYFRAME_TOPIC, STRING, typestore=store)
        reasons = writer.add_connection(EXPLANATION_TOPIC, STRING, typestore=store)
        types = store.types
        for instant in instants:
            when = instant.time_ns
            writer.write(markers, when, store.serialize_cdr(
                _marker_array(types, instant), MARKER_ARRAY))
            writer.write(frames, when, store.serialize_cdr(
                _tf_message(types, instant), TF_TYPE))
            writer.write(titles, when, store.serialize_cdr(
                types[STRING](data=instant.title), STRING))
            if instant.explanation:
                writer.write(reasons, when, store.serialize_cdr(
                    types[STRING](data="\n".join(instant.explanation)), STRING))
    (written,) = bag.glob("*.mcap")
    return written.read_bytes()


def _marker_array(types: Any, instant: Instant) -> Any:
    from .io.bag_writing import ros_header

    header = ros_header(types, instant.time_ns, instant.frame)
    clear = _marker(types, header, Mark("", 0, "cube", (0.0, 0.0, 0.0)), action=3)
    return types["visualization_msgs/msg/MarkerArray"](
        markers=[clear, *(_marker(types, header, mark) for mark in instant.marks)])


def _marker(types: Any, header: Any, mark: Mark, action: int = 0) -> Any:
    """One visualization_msgs/Marker (action 0: add, 3: delete every marker before)."""
    point, colour = types["geometry_msgs/msg/Point"], types["std_msgs/msg/ColorRGBA"]
    return types["visualization_msgs/msg/Marker"](
        header=header, ns=mark.ns, id=mark.id, type=MARKER_TYPES[mark.kind], action=action,
        pose=_ros_pose(types, mark.position, mark.orientation),
        scale=types["geometry_msgs/msg/Vector3"](*mark.scale), color=colour(*mark.colour),
        lifetime=types["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
        frame_locked=False, points=[point(*p) for p in mark.points],
        colors=[colour(*c) for c in mark.colours], texture_resource="",
        texture=types["sensor_msgs/msg/CompressedImage"](
            header=header, format="", data=np.zeros(0, dtype=np.uint8)),
        uv_coordinates=[], text=mark.text, mesh_resource="",
        mesh_file=types["visualization_msgs/msg/MeshFile"](
            filename="", data=np.zeros(0, dtype=np.uint8)),
        mesh_use_embedded_materials=False)


def _tf_message(types: Any, instant: Instant) -> Any:
    from .io.bag_writing import ros_header

    header = ros_header(types, instant.time_ns, instant.frame)
    transforms = [types["geometry_msgs/msg/TransformStamped"](
        header=header, child_frame_id=child,
        transform=types["geometry_msgs/msg/Transform"](
            translation=types["geometry_msgs/msg/Vector3"](*position),
            rotation=types["geometry_msgs/msg/Quaternion"](*orientation)))
        for child, position, orientation in instant.frames]
    return types["tf2_msgs/msg/TFMessage"](transforms=transforms)


def _ros_pose(types: Any, position: _Vector, orientation: _Quaternion) -> Any:
    return types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](*position),
        orientation=types["geometry_msgs/msg/Quaternion"](*orientation))
