"""ROS bags: demonstrations and scenes read from bags, targets written into one.

The bags are written here with rosbags' own writers (a ROS 1 ``.bag``, a ROS 2 sqlite3 bag
and a ROS 2 MCAP bag), into pytest's ``tmp_path`` only.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rosbags")

from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

import kfsem_csp  # noqa: E402
from kfsem_csp import InputFormatError, KfsemError, demonstrations_from_dict, learn  # noqa: E402
from kfsem_csp.io.bags import (  # noqa: E402
    GRIPPER_COMMAND_TOPIC,
    TARGET_TOPIC,
    TARGETS_TOPIC,
    TOOL_FRAME_TOPIC,
    demonstration_from_bag,
    demonstrations_from_bags,
    ros_messages,
    scene_document_from_bag,
    scene_from_bag,
    write_targets_bag,
)

ROOT = Path(__file__).resolve().parent.parent
STACKING = ROOT / "instances" / "stacking"
SECOND = 1_000_000_000
KINDS = ("ros1", "sqlite3", "mcap")
Pose = tuple[tuple[float, float, float], tuple[float, float, float, float]]


# --------------------------------------------------------------------- writing bags


class BagWriter:
    """A small bag of one kind, written with rosbags' writers (messages in time order)."""

    def __init__(self, path: Path, kind: str) -> None:
        self.kind = kind
        if kind == "ros1":
            self.store = get_typestore(Stores.ROS1_NOETIC)
            if "tf2_msgs/msg/TFMessage" not in self.store.types:  # not in rosbags' ROS 1 store
                self.store.register(get_types_from_msg(
                    "geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
            self.writer: Any = Writer1(path)
        else:
            self.store = get_typestore(Stores.ROS2_HUMBLE)
            plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
            self.writer = Writer2(path, version=9, storage_plugin=plugin)
        self.connections: dict[str, Any] = {}

    def __enter__(self) -> BagWriter:
        self.writer.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.writer.close()

    def connection(self, topic: str, msgtype: str) -> Any:
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(topic, msgtype,
                                                                 typestore=self.store)
        return self.connections[topic]

    def write(self, topic: str, msgtype: str, when: int, message: Any) -> None:
        connection = self.connection(topic, msgtype)
        if self.kind == "ros1":
            data = self.store.serialize_ros1(message, msgtype)
        else:
            data = self.store.serialize_cdr(message, msgtype)
        self.writer.write(connection, when, data)

    # messages

    def header(self, when: int, frame: str) -> Any:
        t = self.store.types
        stamp = t["builtin_interfaces/msg/Time"](sec=when // SECOND, nanosec=when % SECOND)
        if self.kind == "ros1":
            return t["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def pose(self, pose: Pose) -> Any:
        t = self.store.types
        (x, y, z), (qx, qy, qz, qw) = pose
        return t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=x, y=y, z=z),
            orientation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))

    def tf(self, when: int, edges: Iterable[tuple[str, str, Pose]], *,
           static: bool = False) -> None:
        t = self.store.types
        transforms = []
        for parent, child, ((x, y, z), (qx, qy, qz, qw)) in edges:
            transforms.append(t["geometry_msgs/msg/TransformStamped"](
                header=self.header(when, parent), child_frame_id=child,
                transform=t["geometry_msgs/msg/Transform"](
                    translation=t["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
                    rotation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))))
        self.write("/tf_static" if static else "/tf", "tf2_msgs/msg/TFMessage", when,
                   t["tf2_msgs/msg/TFMessage"](transforms=transforms))

    def joint(self, when: int, position: float, topic: str = "/gripper") -> None:
        self.joint_state(when, {"finger": position}, topic)

    def joint_state(self, when: int, positions: dict[str, float],
                    topic: str = "/joint_states") -> None:
        """A JointState of named joints (in the dict's order), positions only."""
        import numpy as np

        t = self.store.types
        message = t["sensor_msgs/msg/JointState"](
            header=self.header(when, ""), name=list(positions),
            position=np.array(list(positions.values()), dtype=float),
            velocity=np.array([], dtype=float), effort=np.array([], dtype=float))
        self.write(topic, "sensor_msgs/msg/JointState", when, message)

    def boolean(self, when: int, value: bool, topic: str = "/gripper") -> None:
        self.write(topic, "std_msgs/msg/Bool", when, self.store.types["std_msgs/msg/Bool"](data=value))

    def pose_stamped(self, when: int, frame: str, pose: Pose, topic: str = "/ee") -> None:
        message = self.store.types["geometry_msgs/msg/PoseStamped"](
            header=self.header(when, frame), pose=self.pose(pose))
        self.write(topic, "geometry_msgs/msg/PoseStamped", when, message)

    def pose_array(self, when: int, frame: str, poses: list[Pose], topic: str = "/objects") -> None:
        message = self.store.types["geometry_msgs/msg/PoseArray"](
            header=self.header(when, frame), poses=[self.pose(p) for p in poses])
        self.write(topic, "geometry_msgs/msg/PoseArray", when, message)

    def mark(self, when: int, topic: str = "/keyframe") -> None:
        self.write(topic, "std_msgs/msg/String", when,
                   self.store.types["std_msgs/msg/String"](data="keyframe"))


def bag_path(folder: Path, name: str, kind: str) -> Path:
    return folder / (f"{name}.bag" if kind == "ros1" else name)


def raw(pose: dict[str, Any]) -> Pose:
    p, q = pose["position"], pose["orientation"]
    return (p["x"], p["y"], p["z"]), (q["x"], q["y"], q["z"], q["w"])


def replay(demonstration: dict[str, Any], path: Path, kind: str) -> None:
    """The demonstration as a bag: per keyframe /tf (tool and objects), gripper, a mark."""
    with BagWriter(path, kind) as bag:
        for k, keyframe in enumerate(demonstration["keyframes"]):
            when = (k + 1) * SECOND
            edges = [("world", "tool", raw(keyframe["end_effector"]))]
            edges += [("world", o["id"], raw(o["pose"])) for o in keyframe["objects"]]
            bag.tf(when, edges)
            bag.joint(when, 0.0 if keyframe["gripper"] == "closed" else 0.08)
            bag.mark(when)


def sidecar_of(demonstration: dict[str, Any]) -> dict[str, Any]:
    """The demonstration's objects' attributes and extents (the same in every keyframe)."""
    return {o["id"]: {"attributes": o["attributes"], "extent": o["extent"]}
            for o in demonstration["keyframes"][0]["objects"]}


REPLAY = {"base_frame": "world", "tool_frame": "tool", "gripper_topic": "/gripper",
          "gripper_threshold": 0.04, "keyframes": "topic", "keyframe_topic": "/keyframe"}


@pytest.fixture(scope="module")
def stacking_json() -> dict[str, Any]:
    return json.loads((STACKING / "demonstrations.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def stacking_model(stacking_json: dict[str, Any]) -> kfsem_csp.TaskModel:
    """The JSON's model, with the tool frame the replayed bags are read with (REPLAY's)."""
    return learn(demonstrations_from_dict({**stacking_json, "tool_frame": "tool"}))


# ------------------------------------------------------------- replaying stacking


@pytest.mark.parametrize("kind", KINDS)
def test_stacking_bags_learn_the_json_model(kind: str, tmp_path: Path,
                                            stacking_json: dict[str, Any],
                                            stacking_model: kfsem_csp.TaskModel) -> None:
    sidecars = {}
    for demonstration in stacking_json["demonstrations"]:
        replay(demonstration, bag_path(tmp_path, demonstration["name"], kind), kind)
        sidecars[demonstration["name"]] = sidecar_of(demonstration)
    demos = demonstrations_from_bags(tmp_path, schema=stacking_json["attributes"],
                                     bag_attributes=sidecars, **REPLAY)
    assert [d.name for d in demos.demonstrations] == [
        d["name"] for d in stacking_json["demonstrations"]]
    # Exact: a pose that is a single /tf edge from the base frame is taken as written (no
    # quaternion composition), and float64 goes through ROS 1 and CDR serialization intact.
    # The JSON's "held" flags are not in the bags; the learner derives the same grasps.
    assert learn(demos) == stacking_model


def test_demonstration_dict_matches_the_json(tmp_path: Path,
                                             stacking_json: dict[str, Any]) -> None:
    demonstration = stacking_json["demonstrations"][0]
    replay(demonstration, tmp_path / "one.mcap", "mcap")
    got = demonstration_from_bag(tmp_path / "one.mcap", attributes=sidecar_of(demonstration),
                                 **REPLAY)
    assert got["name"] == "one"
    for mine, theirs in zip(got["keyframes"], demonstration["keyframes"], strict=True):
        assert mine["end_effector"] == theirs["end_effector"]
        assert mine["gripper"] == theirs["gripper"]
        for a, b in zip(mine["objects"], theirs["objects"], strict=True):
            assert a == {k: v for k, v in b.items() if k != "held"}


# -------------------------------------------------------------- keyframe modes


def pose(x: float, y: float, z: float, yaw: float = 0.0) -> Pose:
    qx, qy, qz, qw = Rotation.from_euler("z", yaw).as_quat().tolist()
    return (x, y, z), (qx, qy, qz, qw)


def close(a: dict[str, Any], b: Pose, tolerance: float = 1e-9) -> bool:
    """Same position and rotation (q or -q) within ``tolerance``."""
    position, orientation = raw(a)
    dot = abs(sum(u * v for u, v in zip(orientation, b[1])))
    return math.dist(position, b[0]) <= tolerance and abs(dot - 1) <= tolerance


def chain_bag(path: Path, kind: str = "mcap", *, gripper: bool = True) -> None:
    """world -> base_link (static) -> arm -> tool; cube at world; gripper closes at 2 s."""
    with BagWriter(path, kind) as bag:
        bag.tf(0, [("world", "base_link", pose(1.0, 0.0, 0.0, math.pi / 2))], static=True)
        for k in range(5):
            when = k * SECOND
            bag.tf(when, [("base_link", "arm", pose(0.1 * k, 0.0, 0.5, 0.1 * k)),
                          ("arm", "tool", pose(0.0, 0.0, 0.2)),
                          ("world", "cube", pose(0.5, 0.5, 0.02))])
            if gripper:
                bag.joint(when, 0.0 if k in (2, 3) else 0.08)


def expected_tool(k: int) -> Pose:
    """tool in world at second k: world->base_link * base_link->arm * arm->tool."""
    rotation = Rotation.from_euler("z", math.pi / 2) * Rotation.from_euler("z", 0.1 * k)
    position = (Rotation.from_euler("z", math.pi / 2).apply([0.1 * k, 0.0, 0.5]) + [1.0, 0, 0]
                + rotation.apply([0.0, 0.0, 0.2]))
    x, y, z = position.tolist()
    qx, qy, qz, qw = rotation.as_quat().tolist()
    return (x, y, z), (qx, qy, qz, qw)


CUBE = {"cube": {"attributes": {"color": "red"}, "extent": {"x": 0.04, "y": 0.04, "z": 0.04}}}
CHAIN = {"base_frame": "world", "tool_frame": "tool", "gripper_topic": "/gripper",
         "gripper_threshold": 0.04, "attributes": CUBE}


@pytest.mark.parametrize("kind", KINDS)
def test_gripper_keyframes_compose_the_tf_chain(kind: str, tmp_path: Path) -> None:
    path = bag_path(tmp_path, "chain", kind)
    chain_bag(path, kind)
    demo = demonstration_from_bag(path, **CHAIN)
    frames = demo["keyframes"]
    # start (0 s), close (2 s), open (4 s, also the end)
    assert [k["gripper"] for k in frames] == ["open", "closed", "open"]
    for keyframe, second in zip(frames, (0, 2, 4), strict=True):
        assert close(keyframe["end_effector"], expected_tool(second))
        assert keyframe["objects"] == [{"id": "cube", "pose": {
            "position": {"x": 0.5, "y": 0.5, "z": 0.02},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "attributes": {"color": "red"}, "extent": {"x": 0.04, "y": 0.04, "z": 0.04}}]


def test_base_frame_below_the_root_is_inverted(tmp_path: Path) -> None:
    chain_bag(tmp_path / "chain.mcap")
    demo = demonstration_from_bag(tmp_path / "chain.mcap", **{**CHAIN, "base_frame": "base_link"})
    # the tool in base_link: base_link->arm * arm->tool, at 0 s
    assert close(demo["keyframes"][0]["end_effector"], ((0.0, 0.0, 0.7), (0.0, 0.0, 0.0, 1.0)))
    cube = Rotation.from_euler("z", -math.pi / 2).apply([0.5 - 1.0, 0.5, 0.02]).tolist()
    assert close(demo["keyframes"][0]["objects"][0]["pose"],
                 ((cube[0], cube[1], cube[2]), tuple(Rotation.from_euler(
                     "z", -math.pi / 2).as_quat().tolist())))


def test_gripper_open_below_and_bool(tmp_path: Path) -> None:
    chain_bag(tmp_path / "chain.mcap")
    demo = demonstration_from_bag(tmp_path / "chain.mcap",
                                  **{**CHAIN, "gripper_closed_below": False})
    assert [k["gripper"] for k in demo["keyframes"]] == ["closed", "open", "closed"]
    with BagWriter(tmp_path / "bool.mcap", "mcap") as bag:
        for k in range(4):
            bag.pose_stamped(k * SECOND, "world", pose(0.1 * k, 0, 0.3))
            bag.boolean(k * SECOND, k == 1)
        bag.pose_array(0, "world", [pose(0.5, 0.5, 0.02)])
    demo = demonstration_from_bag(tmp_path / "bool.mcap", base_frame="world", ee_topic="/ee",
                                  gripper_topic="/gripper", object_topic="/objects",
                                  attributes=CUBE)
    assert [k["gripper"] for k in demo["keyframes"]] == ["open", "closed", "open", "open"]
    assert [k["end_effector"]["position"]["x"] for k in demo["keyframes"]] == [
        0.1 * k for k in range(4)]


def test_pose_array_poses_are_the_sidecar_objects_in_order(tmp_path: Path) -> None:
    sidecar = {"B": {"attributes": {"color": "blue"}}, "A": {}}
    with BagWriter(tmp_path / "array.mcap", "mcap") as bag:
        bag.pose_stamped(0, "world", pose(0, 0, 0.3))
        bag.joint(0, 0.08)
        bag.joint(SECOND // 2, 0.0)  # a gripper that never changes is refused
        bag.pose_array(0, "world", [pose(1, 0, 0), pose(2, 0, 0)])
    demo = demonstration_from_bag(tmp_path / "array.mcap", base_frame="world", ee_topic="/ee",
                                  gripper_topic="/gripper", gripper_threshold=0.04,
                                  object_topic="/objects", attributes=sidecar)
    objects = demo["keyframes"][0]["objects"]
    assert [(o["id"], o["pose"]["position"]["x"], o["attributes"]) for o in objects] == [
        ("B", 1.0, {"color": "blue"}), ("A", 2.0, {})]
    with pytest.raises(InputFormatError, match="2 poses but the sidecar lists 1 objects"):
        demonstration_from_bag(tmp_path / "array.mcap", base_frame="world", ee_topic="/ee",
                               gripper_topic="/gripper", object_topic="/objects",
                               attributes={"A": {}})


def test_rest_keyframes(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "rest.mcap", "mcap") as bag:
        bag.joint(0, 0.08)
        bag.joint(SECOND // 2, 0.0)  # a gripper that never changes is refused
        xs = [0.0] * 16 + [0.1 * k for k in range(1, 6)] + [0.5] * 16  # 10 Hz
        for k, x in enumerate(xs):
            bag.pose_stamped(k * SECOND // 10, "world", pose(x, 0, 0.3))
    demo = demonstration_from_bag(tmp_path / "rest.mcap", base_frame="world", ee_topic="/ee",
                                  gripper_topic="/gripper", gripper_threshold=0.04,
                                  keyframes="rest", rest_seconds=1.0, attributes={})
    assert [k["end_effector"]["position"]["x"] for k in demo["keyframes"]] == [0.0, 0.5]
    with pytest.raises(InputFormatError, match="never rests for 5"):
        demonstration_from_bag(tmp_path / "rest.mcap", base_frame="world", ee_topic="/ee",
                               gripper_topic="/gripper", keyframes="rest", rest_seconds=5,
                               attributes={})


def test_rest_keyframes_from_tf(tmp_path: Path) -> None:
    chain_bag(tmp_path / "chain.mcap")  # the arm moves every second: never at rest for 1.5 s
    with pytest.raises(InputFormatError, match="never rests"):
        demonstration_from_bag(tmp_path / "chain.mcap", **CHAIN, keyframes="rest",
                               rest_seconds=1.5)
    demo = demonstration_from_bag(tmp_path / "chain.mcap", **CHAIN, keyframes="rest",
                                  rest_seconds=1.0, rest_tolerance=0.2, rest_angle=0.2)
    assert len(demo["keyframes"]) >= 1


# ------------------------------------------------------------------------ errors


def test_missing_topic_lists_the_topics(tmp_path: Path) -> None:
    chain_bag(tmp_path / "chain.mcap")
    with pytest.raises(InputFormatError, match=r"no topic '/hand'.*/gripper \(sensor_msgs/msg/"
                                               r"JointState\).*/tf \(tf2_msgs/msg/TFMessage\)"):
        demonstration_from_bag(tmp_path / "chain.mcap", **{**CHAIN, "gripper_topic": "/hand"})


def test_frame_without_path_lists_the_frames(tmp_path: Path) -> None:
    chain_bag(tmp_path / "chain.mcap")
    with BagWriter(tmp_path / "island.mcap", "mcap") as bag:
        for when in (0, SECOND):
            bag.tf(when, [("world", "tool", pose(0, 0, 0.3)), ("table", "cube", pose(0, 0, 0))])
        bag.joint(0, 0.08)
        bag.joint(SECOND // 2, 0.0)  # a gripper that never changes is refused
    with pytest.raises(InputFormatError, match=r"frame 'cube' has no transform path to the base "
                                               r"frame 'world'.*frames seen: cube, table, tool"):
        demonstration_from_bag(tmp_path / "island.mcap", **CHAIN)
    with pytest.raises(InputFormatError, match="frame 'hand' is never seen.*frames seen: arm, "
                                               "base_link, cube, tool, world"):
        demonstration_from_bag(tmp_path / "chain.mcap", **{**CHAIN, "tool_frame": "hand"})


def test_wrong_message_type(tmp_path: Path) -> None:
    chain_bag(tmp_path / "chain.mcap")
    with pytest.raises(InputFormatError, match="topic '/tf': has messages of type tf2_msgs/msg/"
                                               "TFMessage, expected sensor_msgs/msg/JointState "
                                               "or std_msgs/msg/Bool"):
        demonstration_from_bag(tmp_path / "chain.mcap", **{**CHAIN, "gripper_topic": "/tf"})
    with pytest.raises(InputFormatError, match="expected geometry_msgs/msg/PoseStamped"):
        demonstration_from_bag(tmp_path / "chain.mcap", base_frame="world", ee_topic="/gripper",
                               gripper_topic="/gripper", attributes=CUBE)


def test_sidecar_object_never_seen(tmp_path: Path) -> None:
    chain_bag(tmp_path / "chain.mcap")
    with pytest.raises(InputFormatError, match="object frame.s. 'ball' never seen in /tf"):
        demonstration_from_bag(tmp_path / "chain.mcap", strict=True,
                               **{**CHAIN, "attributes": {**CUBE, "ball": {}}})
    with pytest.raises(InputFormatError,
                       match=r"object frame\(s\) \[.ball.\] of object_frames have no entry"):
        demonstration_from_bag(tmp_path / "chain.mcap", **CHAIN, object_frames=["ball"])


def test_no_gripper_messages(tmp_path: Path) -> None:
    path = tmp_path / "silent.mcap"
    with BagWriter(path, "mcap") as bag:
        bag.connection("/gripper", "sensor_msgs/msg/JointState")
        bag.tf(0, [("world", "tool", pose(0, 0, 0.3)), ("world", "cube", pose(0, 0, 0))])
    with pytest.raises(InputFormatError, match="topic '/gripper': has no gripper messages"):
        demonstration_from_bag(path, **CHAIN)


def test_ee_topic_in_another_frame(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "ee.mcap", "mcap") as bag:
        bag.pose_stamped(0, "camera", pose(0, 0, 0.3))
        bag.joint(0, 0.08)
        bag.joint(SECOND // 2, 0.0)  # a gripper that never changes is refused
    with pytest.raises(InputFormatError, match="in frame 'camera', not the base frame 'world'"):
        demonstration_from_bag(tmp_path / "ee.mcap", base_frame="world", ee_topic="/ee",
                               gripper_topic="/gripper", attributes={})


def test_bad_paths_and_options(tmp_path: Path) -> None:
    with pytest.raises(InputFormatError, match="does not exist"):
        demonstration_from_bag(tmp_path / "nope.bag", **CHAIN)
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(InputFormatError, match="not a .bag, .mcap or .db3"):
        demonstration_from_bag(tmp_path / "notes.txt", **CHAIN)
    (tmp_path / "broken.bag").write_bytes(b"not a bag")
    with pytest.raises(InputFormatError, match="cannot be read"):
        demonstration_from_bag(tmp_path / "broken.bag", **CHAIN)
    with pytest.raises(InputFormatError, match="exactly one of tool_frame"):
        demonstration_from_bag(tmp_path / "broken.bag", **{**CHAIN, "ee_topic": "/ee"})
    with pytest.raises(InputFormatError, match="keyframes is 'sometimes'"):
        demonstration_from_bag(tmp_path / "broken.bag", **CHAIN, keyframes="sometimes")
    with pytest.raises(InputFormatError, match="unknown key"):
        demonstration_from_bag(tmp_path / "broken.bag",
                               **{**CHAIN, "attributes": {"cube": {"colour": "red"}}})
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputFormatError, match="holds no bags"):
        demonstrations_from_bags(empty, schema={"color": "discrete"}, attributes=CUBE,
                                 base_frame="world", tool_frame="tool", gripper_topic="/gripper")


def test_rosbags_missing(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    with pytest.raises(InputFormatError, match=r'pip install "kfsem-csp\[ros\]"'):
        demonstration_from_bag(tmp_path / "chain.mcap", **CHAIN)


def test_bags_schema_is_validated(tmp_path: Path) -> None:
    chain_bag(tmp_path / "chain.mcap")
    options = {k: v for k, v in CHAIN.items() if k != "attributes"}
    demos = demonstrations_from_bags([tmp_path / "chain.mcap"], schema={"color": "discrete"},
                                     attributes=CUBE, **options)
    assert demos.frame == "world" and [d.name for d in demos.demonstrations] == ["chain"]
    with pytest.raises(InputFormatError, match="color"):  # an undeclared attribute
        demonstrations_from_bags([tmp_path / "chain.mcap"], schema={"size": "continuous"},
                                 attributes=CUBE, **options)


# ------------------------------------------------------------------------- scenes


def test_scene_from_bag(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "scene.mcap", "mcap") as bag:
        for k in range(3):
            bag.tf(k * SECOND, [("world", "cube", pose(0.1 * k, 0, 0.02))])
        bag.tf(0, [("world", "table", pose(0, 0, -0.01))], static=True)
    sidecar = {"cube": {"attributes": {"color": "red"},
                        "extent": {"x": 0.04, "y": 0.04, "z": 0.04}}, "table": {}}
    last = scene_from_bag(tmp_path / "scene.mcap", base_frame="world", attributes=sidecar)
    assert last.frame == "world" and last.object_ids == ("cube", "table")
    assert last.positions[0].tolist() == [0.2, 0.0, 0.02]
    assert last.extents[0].tolist() == [0.04, 0.04, 0.04]
    assert last.attributes["color"][0] == "red"
    middle = scene_from_bag(tmp_path / "scene.mcap", time=1.5, base_frame="world",
                            object_frames=["cube"], attributes=sidecar, tf_max_gap=1.0)
    assert middle.object_ids == ("cube",)  # interpolated between its stamps at 1 and 2 s
    assert middle.positions[0].tolist() == pytest.approx([0.15, 0.0, 0.02], abs=1e-12)
    with pytest.raises(InputFormatError, match="outside the scene's times, 0 to 2.000 s"):
        scene_from_bag(tmp_path / "scene.mcap", time=9.0, base_frame="world", attributes=sidecar)


# ---------------------------------------------------------------------- targets bag


def test_a_scene_from_a_bag_keeps_its_instant_as_its_stamp(tmp_path: Path) -> None:
    start = 1_734_000_000 * SECOND + 3_000_000  # mocap stamps, 3 ms after a whole second
    with BagWriter(tmp_path / "scene.mcap", "mcap") as bag:
        for k in range(3):
            bag.tf(start + k * SECOND, [("world", "cube", pose(0.1 * k, 0, 0.02))])
    sidecar = {"cube": {"attributes": {"color": "red"}}}
    document = scene_document_from_bag(tmp_path / "scene.mcap", base_frame="world",
                                       time=1.0, attributes=sidecar)
    assert document["stamp"] == {"sec": 1_734_000_001, "nanosec": 3_000_000}
    last = scene_from_bag(tmp_path / "scene.mcap", base_frame="world", attributes=sidecar)
    assert last.stamp_ns == start + 2 * SECOND


def test_demonstrations_from_bags_record_the_tool_frame(
        tmp_path: Path, stacking_json: dict[str, Any]) -> None:
    demonstration = stacking_json["demonstrations"][0]
    replay(demonstration, tmp_path / "one.mcap", "mcap")
    demos = demonstrations_from_bags(tmp_path / "one.mcap", schema=stacking_json["attributes"],
                                     attributes=sidecar_of(demonstration), **REPLAY)
    assert (demos.frame, demos.tool_frame) == ("world", "tool")
    assert learn(demos).tool_frame == "tool"


@pytest.fixture(scope="module")
def solution(stacking_model: kfsem_csp.TaskModel) -> kfsem_csp.results.Solution:
    solved = kfsem_csp.solve(stacking_model, kfsem_csp.load_scene(STACKING / "scenes" / "case2.json"))
    assert solved.feasible
    return solved


def test_write_targets_bag_reads_back(tmp_path: Path, solution: kfsem_csp.results.Solution) -> None:
    out = tmp_path / "targets"
    write_targets_bag(solution, out, start_time_ns=5 * SECOND, step_ns=SECOND // 2)
    n = len(solution.targets)
    with AnyReader([out]) as reader:
        assert {t: i.msgcount for t, i in reader.topics.items()} == {
            TARGETS_TOPIC: 1, TARGET_TOPIC: n, GRIPPER_COMMAND_TOPIC: n, TOOL_FRAME_TOPIC: 1,
            "/tf_static": 1}
        got: dict[str, list[tuple[int, Any]]] = {}
        for connection, when, data in reader.messages():
            got.setdefault(connection.topic, []).append(
                (when, reader.deserialize(data, connection.msgtype)))

    def as_pose(p: Any) -> tuple:
        return ((p.position.x, p.position.y, p.position.z),
                (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))

    wanted = [(t.position, t.orientation) for t in solution.targets]
    (when, array), = got[TARGETS_TOPIC]
    assert when == 5 * SECOND and array.header.frame_id == "world"
    assert [as_pose(p) for p in array.poses] == wanted
    assert [as_pose(m.pose) for _, m in got[TARGET_TOPIC]] == wanted
    stamps = [5 * SECOND + k * SECOND // 2 for k in range(n)]
    assert [w for w, _ in got[TARGET_TOPIC]] == stamps == [w for w, _ in got[GRIPPER_COMMAND_TOPIC]]
    assert [m.header.stamp.sec * SECOND + m.header.stamp.nanosec
            for _, m in got[TARGET_TOPIC]] == stamps
    assert [m.data for _, m in got[GRIPPER_COMMAND_TOPIC]] == [
        t.gripper for t in solution.targets]
    with pytest.raises(KfsemError, match="exists already"):
        write_targets_bag(solution, out, start_time_ns=0)


def test_write_refuses_an_infeasible_solution(tmp_path: Path) -> None:
    nothing = kfsem_csp.results.Solution(kfsem_csp.SolveStatus.INFEASIBLE)
    with pytest.raises(KfsemError, match="no targets"):
        write_targets_bag(nothing, tmp_path / "out", start_time_ns=0)
    assert not (tmp_path / "out").exists()


def test_ros_messages(solution: kfsem_csp.results.Solution) -> None:
    messages = ros_messages(solution, start_time_ns=0)
    json.dumps(messages)  # JSON-ready
    assert messages["pose_array"]["header"]["frame_id"] == "world"
    assert len(messages["pose_array"]["poses"]) == len(solution.targets)
    for k, (message, target) in enumerate(zip(messages["targets"], solution.targets, strict=True)):
        assert message["header"] == {"stamp": {"sec": k, "nanosec": 0}, "frame_id": "world"}
        assert raw(message["pose"]) == (target.position, target.orientation)
        assert message["gripper"] == target.gripper
        assert message["group"] == target.group


# ------------------------------------------------------------- the command line


def test_kfsem_import_bag_writes_demonstrations_that_learn_the_json_model(
        tmp_path: Path, stacking_json: dict[str, Any], stacking_model: kfsem_csp.TaskModel,
        capsys: pytest.CaptureFixture[str]) -> None:
    from kfsem_csp.cli import main

    bags, sidecars = tmp_path / "bags", {}
    bags.mkdir()
    for demonstration in stacking_json["demonstrations"]:
        replay(demonstration, bag_path(bags, demonstration["name"], "mcap"), "mcap")
        sidecars[demonstration["name"]] = sidecar_of(demonstration)
    sidecar_file = tmp_path / "sidecars.json"
    sidecar_file.write_text(json.dumps(sidecars), encoding="utf-8")
    out = tmp_path / "demos.json"
    schema = [f"--schema={name}={kind}" for name, kind in stacking_json["attributes"].items()]
    code = main(["import-bag", str(bags), "-o", str(out), "--base-frame", "world",
                 "--tool-frame", "tool", "--gripper-topic", "/gripper", "--gripper-threshold",
                 "0.04", "--keyframes", "topic", "--keyframe-topic", "/keyframe",
                 "--bag-attributes", str(sidecar_file), *schema])
    assert code == 0 and "3 demonstration(s)" in capsys.readouterr().out
    assert json.loads(out.read_text(encoding="utf-8"))["tool_frame"] == "tool"
    assert learn(kfsem_csp.load_demonstrations(out)) == stacking_model
    assert main(["import-bag", str(bags), "-o", str(out), "--base-frame", "world",
                 "--bag-attributes", str(sidecar_file)]) == 2  # exists: --force needed


def test_kfsem_solve_writes_targets_as_ros_messages_and_into_a_bag(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from kfsem_csp.cli import main

    root = STACKING.parent.parent
    model, scene = root / "models" / "stacking.json", STACKING / "scenes" / "two_pairs.json"
    out = tmp_path / "targets"
    assert main(["solve", str(model), str(scene), "--format", "ros", "--bag", str(out)]) == 0
    messages = json.loads(capsys.readouterr().out)
    solution = kfsem_csp.solve(kfsem_csp.load_model(model), kfsem_csp.load_scene(scene))
    assert len(messages["pose_array"]["poses"]) == len(solution.targets)
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as reader:
        assert {c.topic for c in reader.connections} == {
            "/kfsem/targets", "/kfsem/target", "/kfsem/gripper", "/tf_static"}
