"""``kfsem bag-info``: what a ROS bag holds, and the ``kfsem import-bag`` it suggests."""

from __future__ import annotations

import argparse
import json

from .console import EXIT_OK, _reader_may_close, _say


def _bag_info(args: argparse.Namespace) -> int:
    from ..io.bag_info import bag_info
    from ..io.bag_layout import GRIPPER_MIN_DURATION, command_line_names
    from .import_bag import _gripper_threshold

    with command_line_names():  # errors name this command's flags
        info = bag_info(args.bag, gripper_topic=args.gripper_topic,
                        gripper_joints=tuple(args.gripper_joint),
                        gripper_closed_below=not args.gripper_closed_above, clock=args.clock,
                        gripper_threshold=_gripper_threshold(args.gripper_threshold),
                        gripper_min_duration=GRIPPER_MIN_DURATION
                        if args.gripper_min_duration is None else args.gripper_min_duration)
    with _reader_may_close():
        if args.json:
            print(json.dumps(info.to_dict(), indent=1))
        else:
            _say(info.lines())
    return EXIT_OK
