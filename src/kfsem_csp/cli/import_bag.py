"""``kfsem import-bag``: demonstrations (or a scene) from ROS bags (the ros extra)."""

from __future__ import annotations

import argparse
import json
from typing import Any

from ..errors import KfsemError
from ..io.bag_layout import GRIPPER_MIN_DURATION
from ..io.inputs import demonstrations_from_dict, scene_from_dict
from ..io.outputs import write_bytes_atomically
from .console import EXIT_OK, _reader_may_close
from .files import _check_output, _mapping_file


def _schema_option(values: list[str]) -> dict[str, Any]:
    """--schema NAME=KIND (repeatable), or --schema FILE (a JSON/YAML mapping)."""
    if len(values) == 1 and "=" not in values[0]:
        return _mapping_file(values[0], "schema")
    schema = {}
    for value in values:
        name, sep, kind = value.partition("=")
        if not sep or not name:
            raise KfsemError(f"--schema {value!r}: write NAME=discrete or NAME=continuous")
        schema[name] = kind
    return schema


def _import_bag(args: argparse.Namespace) -> int:
    import sys

    from ..io.bag_layout import command_line_names
    from ..io.bag_notes import collected_notes

    # Errors and notes name this command's flags, not Python parameters.
    with command_line_names(), collected_notes() as notes:
        try:
            return _import(args)
        finally:
            with _reader_may_close():
                for noted in notes:
                    print(f"kfsem: note: {noted}", file=sys.stderr)


def _import(args: argparse.Namespace) -> int:
    from ..io.bags import BagLayout, demonstrations_document_from_bags, scene_document_from_bag

    if not args.scene and not (args.schema and args.gripper_topic):
        raise KfsemError("importing demonstrations needs --schema and --gripper-topic")
    _check_output(args.output, [args.bag], args.force)
    sidecar = _mapping_file(args.attributes, "sidecar") if args.attributes else None
    per_bag = _mapping_file(args.bag_attributes, "sidecar") if args.bag_attributes else None
    if args.scene:
        assert sidecar is not None  # --bag-attributes is refused with --scene
        layout = BagLayout(base_frame=args.base_frame, object_frames=args.object_frame,
                           object_topic=args.object_topic, clock=args.clock,
                           tf_max_gap=args.tf_max_gap, strict=args.strict)
        document = scene_document_from_bag(args.bag, layout, time=args.time, attributes=sidecar)
        scene_from_dict(document, source=args.bag)  # validated before it is written
    else:
        schema = _schema_option(args.schema)
        layout = BagLayout(
            base_frame=args.base_frame, tool_frame=args.tool_frame, ee_topic=args.ee_topic,
            gripper_topic=args.gripper_topic, **gripper_reading(args),
            keyframes=args.keyframes or "gripper", keyframe_topic=args.keyframe_topic,
            rest_seconds=_REST_SECONDS if args.rest_seconds is None else args.rest_seconds,
            object_frames=args.object_frame, object_topic=args.object_topic, clock=args.clock,
            tf_max_gap=args.tf_max_gap, strict=args.strict)
        document = demonstrations_document_from_bags(
            args.bag, layout, schema=schema, attributes=sidecar,
            bag_attributes=per_bag)
        demonstrations_from_dict(document, source=args.bag)  # validated before it is written
    write_bytes_atomically(args.output, (json.dumps(document, indent=1) + "\n").encode())
    kind = "a scene" if args.scene else f"{len(document['demonstrations'])} demonstration(s)"
    with _reader_may_close():
        print(f"imported {args.bag} -> {args.output} ({kind})")
    return EXIT_OK


_REST_SECONDS = 1.0


def gripper_reading(args: argparse.Namespace) -> dict[str, Any]:
    """The layout's gripper fields from the options import-bag and bag-info share."""
    return {"gripper_joints": tuple(args.gripper_joint),
            "gripper_threshold": _gripper_threshold(args.gripper_threshold),
            "gripper_closed_below": not args.gripper_closed_above,
            "gripper_min_duration": GRIPPER_MIN_DURATION if args.gripper_min_duration is None
            else args.gripper_min_duration}


def _gripper_threshold(text: str | None) -> tuple[float, ...] | None:
    """--gripper-threshold T (both thresholds) or CLOSE,OPEN; BagLayout checks the values."""
    if text is None:
        return None
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if len(values) not in (1, 2):
        raise KfsemError(f"--gripper-threshold {text!r}: write one position T, or two "
                         "CLOSE,OPEN (e.g. 0.03,0.05)")
    return values
