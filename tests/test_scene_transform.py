"""A scene recorded in another frame, with the transform to the model's frame (io/inputs.py)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import kfsem_csp as kf
from kfsem_csp import InputFormatError


def in_camera_frame(document: dict, turn: Rotation, shift: np.ndarray) -> dict:
    """The same scene written in a frame whose pose in the original frame is (shift, turn)."""
    moved = copy.deepcopy(document)
    back = turn.inv()
    for obj in moved["objects"]:
        p, q = obj["pose"]["position"], obj["pose"]["orientation"]
        position = back.apply(np.array([p["x"], p["y"], p["z"]]) - shift)
        orientation = (back * Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]])).as_quat()
        obj["pose"] = {"position": dict(zip("xyz", position.tolist())),
                       "orientation": dict(zip("xyzw", orientation.tolist()))}
    qx, qy, qz, qw = turn.as_quat().tolist()
    moved["frame"] = "camera"
    moved["transform"] = {"to": document.get("frame", "world"),
                          "pose": {"position": dict(zip("xyz", shift.tolist())),
                                   "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}}
    return moved


@pytest.mark.parametrize("name", ["two_pairs", "case2"])
def test_a_scene_in_another_frame_is_turned_into_the_models(root, bundled_models, name):
    document = json.loads((root / "instances" / "stacking" / "scenes" / f"{name}.json")
                          .read_text())
    turn, shift = Rotation.from_euler("xyz", [5, -3, 80], degrees=True), np.array([0.3, -1.2, 0.8])
    camera = kf.scene_from_dict(in_camera_frame(document, turn, shift))
    world = kf.scene_from_dict(document)
    assert camera.frame == world.frame == "world"
    assert np.allclose(camera.positions, world.positions, atol=1e-12)
    assert np.allclose(np.abs(np.sum(camera.orientations * world.orientations, axis=1)), 1.0)
    model = bundled_models["stacking"]
    a, b = kf.solve(model, camera), kf.solve(model, world)
    assert a.assignment == b.assignment
    for s, t in zip(a.targets, b.targets):
        assert np.allclose(s.position, t.position, atol=1e-9)


def test_without_a_transform_another_frame_is_still_refused(root, bundled_models):
    document = json.loads((root / "instances" / "stacking" / "scenes" / "two_pairs.json")
                          .read_text())
    document["frame"] = "camera"
    with pytest.raises(kf.SceneError, match="express the scene in 'world'"):
        kf.solve(bundled_models["stacking"], kf.scene_from_dict(document))


@pytest.mark.parametrize("transform, message", [
    ({"to": "world"}, "transform"),
    ({"to": "", "pose": {"position": {"x": 0, "y": 0, "z": 0},
                         "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}}, "transform.to"),
    ({"to": "world", "pose": {"position": {"x": 0, "y": 0, "z": 0},
                              "orientation": {"x": 0, "y": 0, "z": 0, "w": 2}}},
     "transform.pose.orientation has length 2"),
    ({"to": "world", "pose": {"position": {"x": 0, "y": 0},
                              "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}},
     "transform.pose.position"),
])
def test_a_bad_transform_says_what_is_wrong(transform, message):
    document = {"format": "kfsem.scene/1", "frame": "camera", "transform": transform,
                "objects": []}
    with pytest.raises(InputFormatError, match=message):
        kf.scene_from_dict(document)
